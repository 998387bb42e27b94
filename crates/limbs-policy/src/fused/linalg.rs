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
/// for `b`, over the rows or terms `gather` lists. Shapes are checked; a mismatch panics (a
/// bug of the caller, never of input data).
fn product(dst: MatMut, a: MatRef, ta: bool, b: MatRef, tb: bool, acc: Accumulate, gather: Gather) {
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
    gather.check(m, k);
    let (gm, gk) = match gather {
        Gather::All => (m, k),
        Gather::Rows(r) => {
            assert!(!ta, "a row gather reads the rows of a plain left operand");
            (r.len(), k)
        }
        Gather::Terms(t) => {
            assert!(!tb, "a term gather reads the rows of a plain right operand");
            (m, t.len())
        }
    };
    if gm == 0 || n == 0 {
        return;
    }
    if gk == 0 {
        if acc == Accumulate::Overwrite {
            for g in 0..gm {
                let i = match gather {
                    Gather::Rows(r) => r[g] as usize,
                    _ => g,
                };
                dst.data[i * dst.stride..i * dst.stride + n].fill(0.0);
            }
        }
        return;
    }
    #[cfg(target_arch = "x86_64")]
    {
        let k = kernel();
        if k != Kernel::GemmCrate && !(ta && tb) {
            hand_written_product(k, dst, a, ta, b, tb, acc, gather);
            return;
        }
    }
    if !matches!(gather, Gather::All) {
        gathered_on_gemm(dst, a, ta, b, tb, acc, gather);
        return;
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

/// A gathered product on the `gemm` crate: the listed rows or terms copied into dense
/// operands first (the hand-written kernels read them in place).
fn gathered_on_gemm(
    dst: MatMut,
    a: MatRef,
    ta: bool,
    b: MatRef,
    tb: bool,
    acc: Accumulate,
    gather: Gather,
) {
    let rows_of = |x: MatRef, list: &[u32]| -> Vec<f32> {
        let mut out = Vec::with_capacity(list.len() * x.cols);
        for &r in list {
            let r = r as usize;
            out.extend_from_slice(&x.data[r * x.stride..r * x.stride + x.cols]);
        }
        out
    };
    match gather {
        Gather::All => unreachable!("only gathered products come here"),
        Gather::Rows(list) => {
            let a2 = rows_of(a, list);
            let n = dst.cols;
            let mut c2 = vec![0.0; list.len() * n];
            product(
                MatMut::new(&mut c2, list.len(), n),
                MatRef::new(&a2, list.len(), a.cols),
                false,
                b,
                tb,
                Accumulate::Overwrite,
                Gather::All,
            );
            for (g, &r) in list.iter().enumerate() {
                let row = &mut dst.data[r as usize * dst.stride..r as usize * dst.stride + n];
                let got = &c2[g * n..(g + 1) * n];
                match acc {
                    Accumulate::Overwrite => row.copy_from_slice(got),
                    Accumulate::Add => row.iter_mut().zip(got).for_each(|(d, &v)| *d += v),
                }
            }
        }
        Gather::Terms(list) => {
            let b2 = rows_of(b, list);
            // The listed terms are rows of `a` when it is used transposed, else columns.
            let (a2, shape) = if ta {
                (rows_of(a, list), (list.len(), a.cols))
            } else {
                let mut out = Vec::with_capacity(a.rows * list.len());
                for i in 0..a.rows {
                    out.extend(list.iter().map(|&p| a.data[i * a.stride + p as usize]));
                }
                (out, (a.rows, list.len()))
            };
            product(
                dst,
                MatRef::new(&a2, shape.0, shape.1),
                ta,
                MatRef::new(&b2, list.len(), b.cols),
                false,
                acc,
                Gather::All,
            );
        }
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
#[allow(clippy::too_many_arguments)]
fn hand_written_product(
    k: Kernel,
    dst: MatMut,
    a: MatRef,
    ta: bool,
    b: MatRef,
    tb: bool,
    acc: Accumulate,
    gather: Gather,
) {
    SCRATCH.with(|cell| {
        let mut buf = cell.borrow_mut();
        let b = oriented(b, tb, &mut buf);
        let (raw, m, n) = Raw::new(dst, a, ta, b, acc == Accumulate::Add, gather);
        // SAFETY: the views are bounds-checked and their shapes agree (checked by
        // `product`), so `raw` addresses only elements inside them.
        unsafe { run_hand_written(k, &raw, m, n) }
    });
}

/// Runs `raw` over `m × n` on the hand-written kernel `k` (AVX-512, else AVX2).
///
/// # Safety
/// `k` must be a kernel this CPU runs (`set_kernel` selects only such), and every element
/// `raw` addresses for `m × n` must lie inside its matrix.
#[cfg(target_arch = "x86_64")]
unsafe fn run_hand_written(k: Kernel, raw: &Raw, m: usize, n: usize) {
    // SAFETY: the caller's contract.
    unsafe {
        match k {
            Kernel::Avx512 => avx512::run(raw, m, n),
            _ => avx2::run(raw, m, n),
        }
    }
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
    /// When not null (and not `add`): `C[i][j] = bias[j] + Σ…`, the `n` values of a bias
    /// row added to every row (the bits of `C` filled with it and then `add`).
    bias: *const f32,
    /// The rows of `A` and `C` that the product's rows `0..m` are (null: the same rows).
    rows: *const u32,
    /// The terms of the sum that steps `0..k` are (null: the same terms): `p` reads
    /// `A(i, terms[p])` and `B[terms[p]]`.
    terms: *const u32,
}

#[cfg(target_arch = "x86_64")]
impl Raw {
    /// `c (+)= op(a) · b` (`op(a)` is `aᵀ` when `ta`) and its `(m, n)`, over the rows and
    /// terms `gather` lists (checked to lie inside the operands by [`Gather::check`]).
    fn new(
        c: MatMut,
        a: MatRef,
        ta: bool,
        b: MatRef,
        add: bool,
        gather: Gather,
    ) -> (Self, usize, usize) {
        let (ai, ap, m, k) = if ta {
            (1, a.stride, a.cols, a.rows)
        } else {
            (a.stride, 1, a.rows, a.cols)
        };
        let (rows, m) = match gather {
            Gather::Rows(r) => (r.as_ptr(), r.len()),
            _ => (std::ptr::null(), m),
        };
        let (terms, k) = match gather {
            Gather::Terms(t) => (t.as_ptr(), t.len()),
            _ => (std::ptr::null(), k),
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
            bias: std::ptr::null(),
            rows,
            terms,
        };
        (raw, m, b.cols)
    }

    /// The row of `A` and `C` that the product's row `i` is.
    ///
    /// # Safety
    /// `i` must be below the product's row count.
    #[inline(always)]
    unsafe fn row(&self, i: usize) -> usize {
        if self.rows.is_null() {
            i
        } else {
            // SAFETY: `i` is below the length of the row list (the caller's contract).
            unsafe { *self.rows.add(i) as usize }
        }
    }

    /// The term of the sum that step `p` is (`GATHER`: from the term list).
    ///
    /// # Safety
    /// `p` must be below `k`; with `GATHER` the term list must be set.
    #[inline(always)]
    unsafe fn term<const GATHER: bool>(&self, p: usize) -> usize {
        if GATHER {
            // SAFETY: `p < k`, the length of the term list (the caller's contract).
            unsafe { *self.terms.add(p) as usize }
        } else {
            p
        }
    }
}

/// Which rows or terms of a product are computed; the others are known to be zero (a row
/// whose input is zero, a term whose factor is zero) or not needed.
#[derive(Debug, Clone, Copy)]
enum Gather<'a> {
    /// Every row, every term.
    All,
    /// Only these rows of `a` and `dst` (others of `dst` untouched).
    Rows(&'a [u32]),
    /// Only these terms of the sum (rows of `aᵀ`'s source and of `b`).
    Terms(&'a [u32]),
}

impl Gather<'_> {
    /// Panics unless every listed row is below `rows` and every listed term below `terms`.
    fn check(self, rows: usize, terms: usize) {
        let (list, bound, what) = match self {
            Gather::All => return,
            Gather::Rows(r) => (r, rows, "gathered row"),
            Gather::Terms(t) => (t, terms, "gathered term"),
        };
        if let Some(&bad) = list.iter().find(|&&x| x as usize >= bound) {
            panic!("{what} {bad} out of range 0..{bound}");
        }
    }
}

/// `dst {=, +=} a · b`.
pub fn matmul(dst: MatMut, a: MatRef, b: MatRef, acc: Accumulate) {
    product(dst, a, false, b, false, acc, Gather::All);
}

/// `dst = bias + a · b`, the `b.cols` values of `bias` added to every row: the bits of
/// filling each row of `dst` with `bias` and then [`matmul`] with [`Accumulate::Add`] (a
/// layer's pre-activations), without the copies on the hand-written kernels.
pub fn matmul_bias(dst: MatMut, a: MatRef, b: MatRef, bias: &[f32]) {
    assert_eq!(bias.len(), b.cols, "bias length");
    assert_eq!(a.cols, b.rows, "inner dimensions differ");
    assert_eq!((dst.rows, dst.cols), (a.rows, b.cols), "destination shape");
    #[cfg(target_arch = "x86_64")]
    {
        let k = kernel();
        if k != Kernel::GemmCrate && a.rows > 0 && a.cols > 0 && b.cols > 0 {
            let (mut raw, m, n) = Raw::new(dst, a, false, b, false, Gather::All);
            raw.bias = bias.as_ptr();
            // SAFETY: the shapes agree (checked above) and the views are bounds-checked;
            // `bias` holds the `n` values the kernels read.
            unsafe { run_hand_written(k, &raw, m, n) };
            return;
        }
    }
    for i in 0..dst.rows {
        let start = i * dst.stride;
        dst.data[start..start + dst.cols].copy_from_slice(bias);
    }
    matmul(dst, a, b, Accumulate::Add);
}

/// `dst[r] {=, +=} a[r] · b` for the rows `r` of `rows` only (the other rows of `dst` are
/// untouched): a level's rows whose input is not zero. Each row gets the bits [`matmul`]
/// gives it.
pub fn matmul_rows(dst: MatMut, a: MatRef, b: MatRef, acc: Accumulate, rows: &[u32]) {
    product(dst, a, false, b, false, acc, Gather::Rows(rows));
}

/// `dst {=, +=} Σ_{q ∈ terms} a[q]ᵀ · b[q]`: [`matmul_tn`] over the listed rows of `a` and
/// `b` only (ascending), e.g. a weight gradient without the rows whose input is zero. On
/// the hand-written kernels this gives the bits of [`matmul_tn`] over all rows when the
/// rows left out contribute exact zeros.
pub fn matmul_tn_rows(dst: MatMut, a: MatRef, b: MatRef, acc: Accumulate, terms: &[u32]) {
    product(dst, a, true, b, false, acc, Gather::Terms(terms));
}

/// `dst {=, +=} aᵀ · b` (weight gradients: inputs transposed times output gradients).
pub fn matmul_tn(dst: MatMut, a: MatRef, b: MatRef, acc: Accumulate) {
    product(dst, a, true, b, false, acc, Gather::All);
}

/// `dst {=, +=} a · bᵀ` (input gradients: output gradients times the weights transposed).
pub fn matmul_nt(dst: MatMut, a: MatRef, b: MatRef, acc: Accumulate) {
    product(dst, a, false, b, true, acc, Gather::All);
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
            let gather = !raw.terms.is_null();
            macro_rules! rows {
                ($r:literal) => {
                    match (width.div_ceil(16), gather) {
                        (1, false) => unsafe { block::<$r, 1, false>(raw, i, j, last) },
                        (2, false) => unsafe { block::<$r, 2, false>(raw, i, j, last) },
                        (3, false) => unsafe { block::<$r, 3, false>(raw, i, j, last) },
                        (_, false) => unsafe { block::<$r, 4, false>(raw, i, j, last) },
                        (1, true) => unsafe { block::<$r, 1, true>(raw, i, j, last) },
                        (2, true) => unsafe { block::<$r, 2, true>(raw, i, j, last) },
                        (3, true) => unsafe { block::<$r, 3, true>(raw, i, j, last) },
                        (_, true) => unsafe { block::<$r, 4, true>(raw, i, j, last) },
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

    /// Product rows `i..i+R` and the `V` vectors of columns from `j` of `C` (the last
    /// masked by `last`); `GATHER`: the terms come from the term list.
    #[target_feature(enable = "avx512f")]
    #[inline]
    unsafe fn block<const R: usize, const V: usize, const GATHER: bool>(
        raw: &Raw,
        i: usize,
        j: usize,
        last: __mmask16,
    ) {
        unsafe {
            let mk = |v: usize| if v + 1 == V { last } else { 0xFFFF };
            let rows: [usize; R] = std::array::from_fn(|r| raw.row(i + r));
            let mut acc = [[_mm512_setzero_ps(); V]; R];
            for p in 0..raw.k {
                let q = raw.term::<GATHER>(p);
                let row = raw.b.add(q * raw.ldb + j);
                let mut bv = [_mm512_setzero_ps(); V];
                for (v, b) in bv.iter_mut().enumerate() {
                    *b = _mm512_maskz_loadu_ps(mk(v), row.add(16 * v));
                }
                for (r, acc_r) in acc.iter_mut().enumerate() {
                    let av = _mm512_set1_ps(*raw.a.add(rows[r] * raw.ai + q * raw.ap));
                    for v in 0..V {
                        acc_r[v] = _mm512_fmadd_ps(av, bv[v], acc_r[v]);
                    }
                }
            }
            for (r, acc_r) in acc.iter().enumerate() {
                let out = raw.c.add(rows[r] * raw.ldc + j);
                for (v, &sum) in acc_r.iter().enumerate() {
                    let dst = out.add(16 * v);
                    let val = if raw.add {
                        _mm512_add_ps(_mm512_maskz_loadu_ps(mk(v), dst), sum)
                    } else if !raw.bias.is_null() {
                        _mm512_add_ps(_mm512_maskz_loadu_ps(mk(v), raw.bias.add(j + 16 * v)), sum)
                    } else {
                        sum
                    };
                    _mm512_mask_storeu_ps(dst, mk(v), val);
                }
            }
        }
    }
}

/// The AVX2 kernel for row-major strided operands ([`Raw`]): 6 rows × up to 16 columns of
/// `C` in registers (12 accumulators), the last 8-column vector masked at the matrix's
/// edge. Each element is summed as the AVX-512 kernel sums it (one FMA per `p`, in order,
/// from zero), so both give the same bits.
#[cfg(target_arch = "x86_64")]
mod avx2 {
    use std::arch::x86_64::*;

    use super::Raw;

    /// Rows of `C` per register block: 6 rows × 2 vectors = 12 accumulators, with the two
    /// vectors of `B` and one broadcast of `A`, 15 of the 16 `ymm` registers.
    const AVX2_ROWS: usize = 6;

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
            let gather = !raw.terms.is_null();
            macro_rules! rows {
                ($r:literal) => {
                    match (width.div_ceil(8), masked, gather) {
                        (1, false, false) => unsafe {
                            block::<$r, 1, false, false>(raw, i, j, last)
                        },
                        (1, true, false) => unsafe { block::<$r, 1, true, false>(raw, i, j, last) },
                        (_, false, false) => unsafe {
                            block::<$r, 2, false, false>(raw, i, j, last)
                        },
                        (_, true, false) => unsafe { block::<$r, 2, true, false>(raw, i, j, last) },
                        (1, false, true) => unsafe { block::<$r, 1, false, true>(raw, i, j, last) },
                        (1, true, true) => unsafe { block::<$r, 1, true, true>(raw, i, j, last) },
                        (_, false, true) => unsafe { block::<$r, 2, false, true>(raw, i, j, last) },
                        (_, true, true) => unsafe { block::<$r, 2, true, true>(raw, i, j, last) },
                    }
                };
            }
            while i + AVX2_ROWS <= m {
                rows!(6);
                i += AVX2_ROWS;
            }
            // The last rows in one block of their own size: a tail of single rows would keep
            // too few independent sums in flight to fill the FMA units.
            match m - i {
                0 => {}
                1 => rows!(1),
                2 => rows!(2),
                3 => rows!(3),
                4 => rows!(4),
                _ => rows!(5),
            }
            j += 16;
        }
    }

    /// Product rows `i..i+R` and the `V` vectors of columns from `j` of `C`; with `MASKED`
    /// the last vector is read and written through `last`; `GATHER`: the terms come from
    /// the term list.
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    unsafe fn block<const R: usize, const V: usize, const MASKED: bool, const GATHER: bool>(
        raw: &Raw,
        i: usize,
        j: usize,
        last: __m256i,
    ) {
        unsafe {
            let edge = |v: usize| MASKED && v + 1 == V;
            let rows: [usize; R] = std::array::from_fn(|r| raw.row(i + r));
            let mut acc = [[_mm256_setzero_ps(); V]; R];
            for p in 0..raw.k {
                let q = raw.term::<GATHER>(p);
                let row = raw.b.add(q * raw.ldb + j);
                let mut bv = [_mm256_setzero_ps(); V];
                for (v, b) in bv.iter_mut().enumerate() {
                    *b = if edge(v) {
                        _mm256_maskload_ps(row.add(8 * v), last)
                    } else {
                        _mm256_loadu_ps(row.add(8 * v))
                    };
                }
                for (r, acc_r) in acc.iter_mut().enumerate() {
                    let av = _mm256_broadcast_ss(&*raw.a.add(rows[r] * raw.ai + q * raw.ap));
                    for v in 0..V {
                        acc_r[v] = _mm256_fmadd_ps(av, bv[v], acc_r[v]);
                    }
                }
            }
            for (r, acc_r) in acc.iter().enumerate() {
                let out = raw.c.add(rows[r] * raw.ldc + j);
                for (v, &sum) in acc_r.iter().enumerate() {
                    let dst = out.add(8 * v);
                    let bias = raw.bias.wrapping_add(j + 8 * v);
                    if edge(v) {
                        let val = if raw.add {
                            _mm256_add_ps(_mm256_maskload_ps(dst, last), sum)
                        } else if !raw.bias.is_null() {
                            _mm256_add_ps(_mm256_maskload_ps(bias, last), sum)
                        } else {
                            sum
                        };
                        _mm256_maskstore_ps(dst, last, val);
                    } else {
                        let val = if raw.add {
                            _mm256_add_ps(_mm256_loadu_ps(dst), sum)
                        } else if !raw.bias.is_null() {
                            _mm256_add_ps(_mm256_loadu_ps(bias), sum)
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

    /// `matmul_bias` gives, on every kernel, the bits of filling the rows with the bias and
    /// then adding the product, into a strided block of a wider buffer (the columns beyond
    /// it untouched), also with no terms and on a masked edge.
    #[test]
    fn a_product_with_a_bias_is_the_bias_then_the_product() {
        let _turn = SWITCHING.lock().unwrap_or_else(|e| e.into_inner());
        for (m, k, n, stride) in [
            (11, 37, 70, 75),
            (6, 40, 64, 64),
            (3, 0, 5, 9),
            (1, 9, 17, 20),
        ] {
            let a: Vec<f32> = (0..m * k).map(|i| (i as f32 * 0.37).sin()).collect();
            let b: Vec<f32> = (0..k * n).map(|i| (i as f32 * 0.11).cos()).collect();
            let bias: Vec<f32> = (0..n).map(|j| (j as f32 * 0.23).sin()).collect();
            let start: Vec<f32> = (0..m * stride).map(|i| i as f32).collect();
            for kern in Kernel::all_supported() {
                set_kernel(kern);
                let mut want = start.clone();
                for i in 0..m {
                    want[i * stride..i * stride + n].copy_from_slice(&bias);
                }
                matmul(
                    MatMut::strided(&mut want, m, n, stride),
                    MatRef::new(&a, m, k),
                    MatRef::new(&b, k, n),
                    Accumulate::Add,
                );
                let mut got = start.clone();
                matmul_bias(
                    MatMut::strided(&mut got, m, n, stride),
                    MatRef::new(&a, m, k),
                    MatRef::new(&b, k, n),
                    &bias,
                );
                let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&got), bits(&want), "{kern:?}, {m}x{k}x{n}");
            }
        }
        set_kernel(Kernel::best());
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

    /// A row gather computes the listed rows exactly as the whole product does and leaves
    /// the others alone; a term gather over the rows whose input is not zero gives the
    /// whole product's bits on the hand-written kernels (the zeros add nothing to an
    /// in-order sum) and the same sums within rounding on the gemm crate.
    #[test]
    fn gathered_rows_and_terms_match_the_whole_product() {
        let _turn = SWITCHING.lock().unwrap_or_else(|e| e.into_inner());
        let (m, k, n) = (13, 37, 38);
        let mut a: Vec<f32> = (0..m * k).map(|i| (i as f32 * 0.37).sin()).collect();
        let b: Vec<f32> = (0..k * n).map(|i| (i as f32 * 0.11).cos()).collect();
        let listed: Vec<u32> = vec![0, 2, 3, 4, 5, 6, 7, 8, 11];
        for i in (0..m).filter(|i| !listed.contains(&(*i as u32))) {
            a[i * k..(i + 1) * k].fill(0.0);
        }
        let dz: Vec<f32> = (0..m * n).map(|i| (i as f32 * 0.23).sin()).collect();
        for kern in [Kernel::GemmCrate, Kernel::Avx512, Kernel::Avx2] {
            set_kernel(kern);
            let exact = kernel() != Kernel::GemmCrate;
            let same = |got: &[f32], want: &[f32], what: &str| {
                if exact {
                    assert_eq!(got, want, "{kern:?} {what}");
                } else {
                    for (g, w) in got.iter().zip(want) {
                        assert!((g - w).abs() < 1e-4, "{kern:?} {what}: {g} vs {w}");
                    }
                }
            };
            for acc in [Accumulate::Overwrite, Accumulate::Add] {
                let start: Vec<f32> = (0..m * n).map(|i| (i as f32 * 0.07).sin()).collect();
                let mut whole = start.clone();
                matmul(
                    MatMut::new(&mut whole, m, n),
                    MatRef::new(&a, m, k),
                    MatRef::new(&b, k, n),
                    acc,
                );
                let mut rows = start.clone();
                matmul_rows(
                    MatMut::new(&mut rows, m, n),
                    MatRef::new(&a, m, k),
                    MatRef::new(&b, k, n),
                    acc,
                    &listed,
                );
                for i in 0..m {
                    let row = i * n..(i + 1) * n;
                    if listed.contains(&(i as u32)) {
                        same(&rows[row.clone()], &whole[row], "listed row");
                    } else {
                        assert_eq!(rows[row.clone()], start[row], "{kern:?} unlisted row");
                    }
                }
                let start: Vec<f32> = (0..k * n).map(|i| (i as f32 * 0.05).cos()).collect();
                let mut whole = start.clone();
                matmul_tn(
                    MatMut::new(&mut whole, k, n),
                    MatRef::new(&a, m, k),
                    MatRef::new(&dz, m, n),
                    acc,
                );
                let mut terms = start.clone();
                matmul_tn_rows(
                    MatMut::new(&mut terms, k, n),
                    MatRef::new(&a, m, k),
                    MatRef::new(&dz, m, n),
                    acc,
                    &listed,
                );
                same(&terms, &whole, "term gather");
            }
        }
        set_kernel(Kernel::best());
    }

    #[test]
    #[should_panic(expected = "gathered row 9 out of range 0..9")]
    fn a_gathered_row_outside_the_matrix_is_refused() {
        let (a, b) = (vec![1.0; 9 * 2], vec![1.0; 2 * 3]);
        let mut c = vec![0.0; 9 * 3];
        matmul_rows(
            MatMut::new(&mut c, 9, 3),
            MatRef::new(&a, 9, 2),
            MatRef::new(&b, 2, 3),
            Accumulate::Overwrite,
            &[1, 9],
        );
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
