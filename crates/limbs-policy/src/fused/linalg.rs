//! Safe row-major matrix products, single-threaded (the caller splits work across threads
//! itself, so that results do not depend on the thread count).
//!
//! Every matrix is a row-major `f32` slice with an explicit row stride (elements), so that
//! a block of columns of a wider buffer can be read or written in place.
//!
//! Three kernels compute the same products: the `gemm` crate, and two hand-written ones
//! (`std::arch`, AVX-512 and AVX2 with FMA) for the policies' small shapes (a few hundred
//! rows, 32–136 deep, 32–64 wide), which gemm packs anew on every call. The widest the CPU
//! has is used ([`Kernel::best`]); `limbs bench --learning` times every kernel the CPU runs
//! in one run (BENCHMARKS.md). The two hand-written kernels sum each output element in the
//! same order with the same fused multiply-adds, so they give the same bits, and every
//! output row is the same whatever the number of rows. Transposed operands are copied into
//! a transposed scratch first (1–2 % of a product's work at these shapes), so one kernel
//! serves all three products. The choice is made once per process, so results are
//! reproducible on one machine.

use std::cell::RefCell;
use std::sync::atomic::{AtomicU8, Ordering};

use gemm::{gemm, Parallelism};

/// Which implementation computes the products.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kernel {
    /// The `gemm` crate (any CPU).
    GemmCrate,
    /// The hand-written AVX-512 kernel (x86-64 CPUs with AVX-512F).
    Avx512,
    /// The hand-written AVX2 kernel (x86-64 CPUs with AVX2 and FMA).
    Avx2,
}

impl Kernel {
    /// Whether this CPU runs the kernel.
    pub fn supported(self) -> bool {
        match self {
            Kernel::GemmCrate => true,
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx512 => std::arch::is_x86_feature_detected!("avx512f"),
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx2 => {
                std::arch::is_x86_feature_detected!("avx2")
                    && std::arch::is_x86_feature_detected!("fma")
            }
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    /// Every kernel this CPU runs, the `gemm` crate first.
    pub fn all_supported() -> Vec<Self> {
        [Kernel::GemmCrate, Kernel::Avx2, Kernel::Avx512]
            .into_iter()
            .filter(|k| k.supported())
            .collect()
    }

    /// The fastest kernel this CPU runs: AVX-512, else AVX2, else the `gemm` crate.
    pub fn best() -> Self {
        [Kernel::Avx512, Kernel::Avx2]
            .into_iter()
            .find(|k| k.supported())
            .unwrap_or(Kernel::GemmCrate)
    }

    /// The kernel's short name: `"gemm"`, `"avx512"` or `"avx2"`.
    pub fn name(self) -> &'static str {
        match self {
            Kernel::GemmCrate => "gemm",
            Kernel::Avx512 => "avx512",
            Kernel::Avx2 => "avx2",
        }
    }
}

/// 0: not chosen yet, 1: gemm crate, 2: AVX-512, 3: AVX2.
static KERNEL: AtomicU8 = AtomicU8::new(0);

/// The kernel in use (chosen by [`Kernel::best`] on first use unless [`set_kernel`] was called).
pub fn kernel() -> Kernel {
    match KERNEL.load(Ordering::Relaxed) {
        1 => Kernel::GemmCrate,
        2 => Kernel::Avx512,
        3 => Kernel::Avx2,
        _ => {
            let k = Kernel::best();
            set_kernel(k);
            k
        }
    }
}

/// Chooses the kernel for the whole process (benchmarks compare them). A kernel the CPU
/// cannot run falls back to the `gemm` crate.
pub fn set_kernel(k: Kernel) {
    let k = if k.supported() { k } else { Kernel::GemmCrate };
    KERNEL.store(
        match k {
            Kernel::GemmCrate => 1,
            Kernel::Avx512 => 2,
            Kernel::Avx2 => 3,
        },
        Ordering::Relaxed,
    );
}

thread_local! {
    /// Scratch for a transposed right operand of the hand-written kernels.
    static SCRATCH: RefCell<Vec<f32>> = const { RefCell::new(Vec::new()) };
}

/// A read-only row-major matrix view: `rows × cols` elements, row `i` starting at
/// `data[i · stride]`.
#[derive(Debug, Clone, Copy)]
pub struct MatRef<'a> {
    /// The elements.
    pub data: &'a [f32],
    /// Rows.
    pub rows: usize,
    /// Columns.
    pub cols: usize,
    /// Elements between the starts of consecutive rows (≥ `cols`).
    pub stride: usize,
}

impl<'a> MatRef<'a> {
    /// A dense `rows × cols` matrix (stride = cols).
    pub fn new(data: &'a [f32], rows: usize, cols: usize) -> Self {
        Self::strided(data, rows, cols, cols)
    }

    /// A `rows × cols` block whose rows are `stride` elements apart.
    pub fn strided(data: &'a [f32], rows: usize, cols: usize, stride: usize) -> Self {
        let m = Self {
            data,
            rows,
            cols,
            stride,
        };
        m.check();
        m
    }

    fn check(&self) {
        assert!(self.stride >= self.cols, "stride below the column count");
        if self.rows > 0 && self.cols > 0 {
            assert!(
                (self.rows - 1) * self.stride + self.cols <= self.data.len(),
                "matrix view out of bounds"
            );
        }
    }
}

/// A writable row-major matrix view (see [`MatRef`]).
#[derive(Debug)]
pub struct MatMut<'a> {
    /// The elements.
    pub data: &'a mut [f32],
    /// Rows.
    pub rows: usize,
    /// Columns.
    pub cols: usize,
    /// Elements between the starts of consecutive rows (≥ `cols`).
    pub stride: usize,
}

impl<'a> MatMut<'a> {
    /// A dense `rows × cols` matrix.
    pub fn new(data: &'a mut [f32], rows: usize, cols: usize) -> Self {
        Self::strided(data, rows, cols, cols)
    }

    /// A `rows × cols` block whose rows are `stride` elements apart.
    pub fn strided(data: &'a mut [f32], rows: usize, cols: usize, stride: usize) -> Self {
        MatRef::strided(data, rows, cols, stride);
        Self {
            data,
            rows,
            cols,
            stride,
        }
    }
}

/// Whether a product overwrites its destination or adds to it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Accumulate {
    /// `dst = a · b`.
    Overwrite,
    /// `dst += a · b`.
    Add,
}

/// `dst (m × n) {=, +=} op(a) · op(b)` where `op(a)` is `a` or its transpose (`ta`), same
/// for `b`. Shapes are checked; a mismatch panics (a bug of the caller, never of input data).
fn product(dst: MatMut, a: MatRef, ta: bool, b: MatRef, tb: bool, acc: Accumulate) {
    let (m, k) = if ta {
        (a.cols, a.rows)
    } else {
        (a.rows, a.cols)
    };
    let (kb, n) = if tb {
        (b.cols, b.rows)
    } else {
        (b.rows, b.cols)
    };
    assert_eq!(k, kb, "inner dimensions differ");
    assert_eq!((dst.rows, dst.cols), (m, n), "destination shape");
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 {
        if acc == Accumulate::Overwrite {
            for i in 0..m {
                dst.data[i * dst.stride..i * dst.stride + n].fill(0.0);
            }
        }
        return;
    }
    #[cfg(target_arch = "x86_64")]
    {
        let k = kernel();
        if k != Kernel::GemmCrate && !(ta && tb) {
            hand_written_product(k, dst, a, ta, b, tb, acc);
            return;
        }
    }
    // Strides in elements: (column stride, row stride) of each operand as used.
    let (a_cs, a_rs) = if ta {
        (a.stride as isize, 1)
    } else {
        (1, a.stride as isize)
    };
    let (b_cs, b_rs) = if tb {
        (b.stride as isize, 1)
    } else {
        (1, b.stride as isize)
    };
    // SAFETY: the views were bounds-checked at construction and the shapes above agree, so
    // every element gemm reads or writes lies inside its slice; `dst` is borrowed mutably
    // and cannot alias `a` or `b`.
    unsafe {
        gemm(
            m,
            n,
            k,
            dst.data.as_mut_ptr(),
            1,
            dst.stride as isize,
            acc == Accumulate::Add,
            a.data.as_ptr(),
            a_cs,
            a_rs,
            b.data.as_ptr(),
            b_cs,
            b_rs,
            1.0,
            1.0,
            false,
            false,
            false,
            Parallelism::None,
        );
    }
}

/// `a`, or its transpose copied into `buf` (dense).
#[cfg(target_arch = "x86_64")]
fn oriented<'b>(a: MatRef<'b>, transpose: bool, buf: &'b mut Vec<f32>) -> MatRef<'b> {
    if !transpose {
        return a;
    }
    buf.clear();
    buf.resize(a.rows * a.cols, 0.0);
    for i in 0..a.rows {
        let row = &a.data[i * a.stride..i * a.stride + a.cols];
        for (j, &v) in row.iter().enumerate() {
            buf[j * a.rows + i] = v;
        }
    }
    MatRef::new(buf, a.cols, a.rows)
}

/// `dst (+)= op(a) · op(b)` on a hand-written kernel (`k` is not the gemm crate, and not
/// both operands transposed): `op(a) = aᵀ` is read in place, a transposed `b` is copied
/// transposed first.
#[cfg(target_arch = "x86_64")]
fn hand_written_product(
    k: Kernel,
    dst: MatMut,
    a: MatRef,
    ta: bool,
    b: MatRef,
    tb: bool,
    acc: Accumulate,
) {
    SCRATCH.with(|cell| {
        let mut buf = cell.borrow_mut();
        let b = oriented(b, tb, &mut buf);
        let (raw, m, n) = Raw::new(dst, a, ta, b, acc == Accumulate::Add);
        // SAFETY: `set_kernel` selects a hand-written kernel only where the CPU runs it;
        // the views are bounds-checked and their shapes agree (checked by `product`), so
        // `raw` addresses only elements inside them.
        unsafe {
            match k {
                Kernel::Avx512 => avx512::run(&raw, m, n),
                _ => avx2::run(&raw, m, n),
            }
        }
    });
}

/// Raw parts of one product for the hand-written kernels: `C[i][j] (+)= Σ_p A(i, p) · B[p][j]`
/// over `p` in order, where `A(i, p)` is `a[i·ai + p·ap]` (so that `Aᵀ` is the same code
/// with the strides swapped).
#[cfg(target_arch = "x86_64")]
struct Raw {
    a: *const f32,
    ai: usize,
    ap: usize,
    b: *const f32,
    ldb: usize,
    c: *mut f32,
    ldc: usize,
    k: usize,
    add: bool,
}

#[cfg(target_arch = "x86_64")]
impl Raw {
    /// `c (+)= op(a) · b` (`op(a)` is `aᵀ` when `ta`) and its `(m, n)`.
    fn new(c: MatMut, a: MatRef, ta: bool, b: MatRef, add: bool) -> (Self, usize, usize) {
        let (ai, ap, m, k) = if ta {
            (1, a.stride, a.cols, a.rows)
        } else {
            (a.stride, 1, a.rows, a.cols)
        };
        let raw = Raw {
            a: a.data.as_ptr(),
            ai,
            ap,
            b: b.data.as_ptr(),
            ldb: b.stride,
            c: c.data.as_mut_ptr(),
            ldc: c.stride,
            k,
            add,
        };
        (raw, m, b.cols)
    }
}

/// `dst {=, +=} a · b`.
pub fn matmul(dst: MatMut, a: MatRef, b: MatRef, acc: Accumulate) {
    product(dst, a, false, b, false, acc);
}

/// `dst {=, +=} aᵀ · b` (weight gradients: inputs transposed times output gradients).
pub fn matmul_tn(dst: MatMut, a: MatRef, b: MatRef, acc: Accumulate) {
    product(dst, a, true, b, false, acc);
}

/// `dst {=, +=} a · bᵀ` (input gradients: output gradients times the weights transposed).
pub fn matmul_nt(dst: MatMut, a: MatRef, b: MatRef, acc: Accumulate) {
    product(dst, a, false, b, true, acc);
}

/// The AVX-512 kernel for row-major strided operands ([`Raw`]): 4 rows × up to 64 columns
/// of `C` in registers, the last 16-column vector masked at the matrix's edge.
#[cfg(target_arch = "x86_64")]
mod avx512 {
    use std::arch::x86_64::*;

    use super::Raw;

    /// Lane mask of the `len` (≤ 16) columns of a vector.
    #[inline]
    fn mask(len: usize) -> __mmask16 {
        if len >= 16 {
            0xFFFF
        } else {
            ((1u32 << len) - 1) as __mmask16
        }
    }

    /// `C (+)= A · B` over `m × n` (see [`Raw`]).
    ///
    /// # Safety
    /// The CPU must have AVX-512F; every element `raw` addresses for `m × n` must lie
    /// inside its matrix.
    #[target_feature(enable = "avx512f")]
    pub unsafe fn run(raw: &Raw, m: usize, n: usize) {
        let mut j = 0;
        while j < n {
            let width = (n - j).min(64);
            let last = mask(width - 16 * ((width - 1) / 16));
            let mut i = 0;
            macro_rules! rows {
                ($r:literal) => {
                    match width.div_ceil(16) {
                        1 => unsafe { block::<$r, 1>(raw, i, j, last) },
                        2 => unsafe { block::<$r, 2>(raw, i, j, last) },
                        3 => unsafe { block::<$r, 3>(raw, i, j, last) },
                        _ => unsafe { block::<$r, 4>(raw, i, j, last) },
                    }
                };
            }
            while i + 4 <= m {
                rows!(4);
                i += 4;
            }
            while i < m {
                rows!(1);
                i += 1;
            }
            j += 64;
        }
    }

    /// Rows `i..i+R` and the `V` vectors of columns from `j` of `C` (the last masked by `last`).
    #[target_feature(enable = "avx512f")]
    #[inline]
    unsafe fn block<const R: usize, const V: usize>(
        raw: &Raw,
        i: usize,
        j: usize,
        last: __mmask16,
    ) {
        unsafe {
            let mk = |v: usize| if v + 1 == V { last } else { 0xFFFF };
            let mut acc = [[_mm512_setzero_ps(); V]; R];
            for p in 0..raw.k {
                let row = raw.b.add(p * raw.ldb + j);
                let mut bv = [_mm512_setzero_ps(); V];
                for (v, b) in bv.iter_mut().enumerate() {
                    *b = _mm512_maskz_loadu_ps(mk(v), row.add(16 * v));
                }
                for (r, acc_r) in acc.iter_mut().enumerate() {
                    let av = _mm512_set1_ps(*raw.a.add((i + r) * raw.ai + p * raw.ap));
                    for v in 0..V {
                        acc_r[v] = _mm512_fmadd_ps(av, bv[v], acc_r[v]);
                    }
                }
            }
            for (r, acc_r) in acc.iter().enumerate() {
                let out = raw.c.add((i + r) * raw.ldc + j);
                for (v, &sum) in acc_r.iter().enumerate() {
                    let dst = out.add(16 * v);
                    let val = if raw.add {
                        _mm512_add_ps(_mm512_maskz_loadu_ps(mk(v), dst), sum)
                    } else {
                        sum
                    };
                    _mm512_mask_storeu_ps(dst, mk(v), val);
                }
            }
        }
    }
}

/// The AVX2 kernel for row-major strided operands ([`Raw`]): 4 rows × up to 16 columns of
/// `C` in registers (8 accumulators), the last 8-column vector masked at the matrix's
/// edge. Each element is summed as the AVX-512 kernel sums it (one FMA per `p`, in order,
/// from zero), so both give the same bits.
#[cfg(target_arch = "x86_64")]
mod avx2 {
    use std::arch::x86_64::*;

    use super::Raw;

    /// `MASKS[8 - len..16 - len]`: `len` (1..=8) lanes on, the rest off.
    static MASKS: [i32; 16] = [-1, -1, -1, -1, -1, -1, -1, -1, 0, 0, 0, 0, 0, 0, 0, 0];

    /// `C (+)= A · B` over `m × n` (see [`Raw`]).
    ///
    /// # Safety
    /// The CPU must have AVX2 and FMA; every element `raw` addresses for `m × n` must lie
    /// inside its matrix.
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn run(raw: &Raw, m: usize, n: usize) {
        let mut j = 0;
        while j < n {
            let width = (n - j).min(16);
            let tail = width - 8 * ((width - 1) / 8);
            // SAFETY: `tail` is in 1..=8, so the 8 lanes read lie inside `MASKS`.
            let last = unsafe { _mm256_loadu_si256(MASKS.as_ptr().add(8 - tail).cast()) };
            let masked = tail < 8;
            let mut i = 0;
            macro_rules! rows {
                ($r:literal) => {
                    match (width.div_ceil(8), masked) {
                        (1, false) => unsafe { block::<$r, 1, false>(raw, i, j, last) },
                        (1, true) => unsafe { block::<$r, 1, true>(raw, i, j, last) },
                        (_, false) => unsafe { block::<$r, 2, false>(raw, i, j, last) },
                        (_, true) => unsafe { block::<$r, 2, true>(raw, i, j, last) },
                    }
                };
            }
            while i + 4 <= m {
                rows!(4);
                i += 4;
            }
            while i < m {
                rows!(1);
                i += 1;
            }
            j += 16;
        }
    }

    /// Rows `i..i+R` and the `V` vectors of columns from `j` of `C`; with `MASKED` the last
    /// vector is read and written through `last`.
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    unsafe fn block<const R: usize, const V: usize, const MASKED: bool>(
        raw: &Raw,
        i: usize,
        j: usize,
        last: __m256i,
    ) {
        unsafe {
            let edge = |v: usize| MASKED && v + 1 == V;
            let mut acc = [[_mm256_setzero_ps(); V]; R];
            for p in 0..raw.k {
                let row = raw.b.add(p * raw.ldb + j);
                let mut bv = [_mm256_setzero_ps(); V];
                for (v, b) in bv.iter_mut().enumerate() {
                    *b = if edge(v) {
                        _mm256_maskload_ps(row.add(8 * v), last)
                    } else {
                        _mm256_loadu_ps(row.add(8 * v))
                    };
                }
                for (r, acc_r) in acc.iter_mut().enumerate() {
                    let av = _mm256_broadcast_ss(&*raw.a.add((i + r) * raw.ai + p * raw.ap));
                    for v in 0..V {
                        acc_r[v] = _mm256_fmadd_ps(av, bv[v], acc_r[v]);
                    }
                }
            }
            for (r, acc_r) in acc.iter().enumerate() {
                let out = raw.c.add((i + r) * raw.ldc + j);
                for (v, &sum) in acc_r.iter().enumerate() {
                    let dst = out.add(8 * v);
                    if edge(v) {
                        let val = if raw.add {
                            _mm256_add_ps(_mm256_maskload_ps(dst, last), sum)
                        } else {
                            sum
                        };
                        _mm256_maskstore_ps(dst, last, val);
                    } else {
                        let val = if raw.add {
                            _mm256_add_ps(_mm256_loadu_ps(dst), sum)
                        } else {
                            sum
                        };
                        _mm256_storeu_ps(dst, val);
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The kernel is process-wide: the tests that switch it take turns.
    static SWITCHING: std::sync::Mutex<()> = std::sync::Mutex::new(());

    fn naive(a: &[f32], b: &[f32], m: usize, k: usize, n: usize) -> Vec<f32> {
        let mut c = vec![0.0; m * n];
        for i in 0..m {
            for j in 0..n {
                c[i * n + j] = (0..k).map(|p| a[i * k + p] * b[p * n + j]).sum();
            }
        }
        c
    }

    fn transpose(a: &[f32], rows: usize, cols: usize) -> Vec<f32> {
        let mut t = vec![0.0; a.len()];
        for i in 0..rows {
            for j in 0..cols {
                t[j * rows + i] = a[i * cols + j];
            }
        }
        t
    }

    #[test]
    fn the_three_products_match_a_naive_loop() {
        // Every kernel (one the CPU lacks falls back to the gemm crate), on shapes with row
        // and column tails.
        let _turn = SWITCHING.lock().unwrap_or_else(|e| e.into_inner());
        for kernel in [Kernel::GemmCrate, Kernel::Avx512, Kernel::Avx2] {
            set_kernel(kernel);
            for (m, k, n) in [(7, 5, 3), (9, 37, 70), (4, 64, 64), (1, 1, 17)] {
                products_match(m, k, n);
            }
        }
        set_kernel(Kernel::best());
    }

    fn products_match(m: usize, k: usize, n: usize) {
        let a: Vec<f32> = (0..m * k).map(|i| (i as f32 * 0.37).sin()).collect();
        let b: Vec<f32> = (0..k * n).map(|i| (i as f32 * 0.11).cos()).collect();
        let want = naive(&a, &b, m, k, n);
        let close = |got: &[f32]| {
            for (g, w) in got.iter().zip(&want) {
                assert!((g - w).abs() < 1e-4, "{g} vs {w}");
            }
        };
        let mut c = vec![9.0; m * n];
        matmul(
            MatMut::new(&mut c, m, n),
            MatRef::new(&a, m, k),
            MatRef::new(&b, k, n),
            Accumulate::Overwrite,
        );
        close(&c);
        let at = transpose(&a, m, k);
        matmul_tn(
            MatMut::new(&mut c, m, n),
            MatRef::new(&at, k, m),
            MatRef::new(&b, k, n),
            Accumulate::Overwrite,
        );
        close(&c);
        let bt = transpose(&b, k, n);
        c.fill(1.0);
        matmul_nt(
            MatMut::new(&mut c, m, n),
            MatRef::new(&a, m, k),
            MatRef::new(&bt, n, k),
            Accumulate::Add,
        );
        for (g, w) in c.iter().zip(&want) {
            assert!((g - (w + 1.0)).abs() < 1e-4);
        }
    }

    /// The hand-written kernels give exactly the bits of summing `a(i, p) · b(p, j)` over `p`
    /// in order with one fused multiply-add each, from zero (then adding to `dst` when
    /// accumulating): so AVX2 and AVX-512 agree bit for bit, and a row does not depend on
    /// how many rows come with it.
    #[test]
    fn hand_written_kernels_sum_in_order_with_fused_multiply_adds() {
        let _turn = SWITCHING.lock().unwrap_or_else(|e| e.into_inner());
        let (m, k, n) = (11, 37, 70);
        let a: Vec<f32> = (0..m * k).map(|i| (i as f32 * 0.37).sin()).collect();
        let b: Vec<f32> = (0..k * n).map(|i| (i as f32 * 0.11).cos()).collect();
        let at = transpose(&a, m, k);
        let bt = transpose(&b, k, n);
        let start: Vec<f32> = (0..m * n).map(|i| (i as f32 * 0.07).sin()).collect();
        let fma = |i: usize, j: usize| {
            (0..k).fold(0.0f32, |acc, p| a[i * k + p].mul_add(b[p * n + j], acc))
        };
        let tested: Vec<Kernel> = [Kernel::Avx2, Kernel::Avx512]
            .into_iter()
            .filter(|k| k.supported())
            .collect();
        for &kern in &tested {
            set_kernel(kern);
            for add in [false, true] {
                let acc = if add {
                    Accumulate::Add
                } else {
                    Accumulate::Overwrite
                };
                let want: Vec<f32> = (0..m * n)
                    .map(|e| {
                        let s = fma(e / n, e % n);
                        if add {
                            start[e] + s
                        } else {
                            s
                        }
                    })
                    .collect();
                let mut c = start.clone();
                matmul(
                    MatMut::new(&mut c, m, n),
                    MatRef::new(&a, m, k),
                    MatRef::new(&b, k, n),
                    acc,
                );
                assert_eq!(c, want, "{kern:?} a·b, add {add}");
                let mut c = start.clone();
                matmul_tn(
                    MatMut::new(&mut c, m, n),
                    MatRef::new(&at, k, m),
                    MatRef::new(&b, k, n),
                    acc,
                );
                assert_eq!(c, want, "{kern:?} aᵀ·b, add {add}");
                let mut c = start.clone();
                matmul_nt(
                    MatMut::new(&mut c, m, n),
                    MatRef::new(&a, m, k),
                    MatRef::new(&bt, n, k),
                    acc,
                );
                assert_eq!(c, want, "{kern:?} a·bᵀ, add {add}");
            }
        }
        set_kernel(Kernel::best());
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            assert!(!tested.is_empty(), "this CPU runs the AVX2 kernel");
        }
    }

    #[test]
    fn a_column_block_of_a_wider_buffer_is_read_and_written_in_place() {
        // a is the last 2 of 4 columns; the result goes to columns 1..3 of a 5-wide buffer.
        let a = [0., 0., 1., 2., 0., 0., 3., 4.];
        let b = [1., 0., 0., 1.];
        let mut dst = [0.0f32; 10];
        matmul(
            MatMut::strided(&mut dst[1..], 2, 2, 5),
            MatRef::strided(&a[2..], 2, 2, 4),
            MatRef::new(&b, 2, 2),
            Accumulate::Overwrite,
        );
        assert_eq!(dst, [0., 1., 2., 0., 0., 0., 3., 4., 0., 0.]);
    }
}
