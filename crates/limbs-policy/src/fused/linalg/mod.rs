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
mod avx512;

/// The AVX2 kernel for row-major strided operands ([`Raw`]): 6 rows × up to 16 columns of
/// `C` in registers (12 accumulators), the last 8-column vector masked at the matrix's
/// edge. Each element is summed as the AVX-512 kernel sums it (one FMA per `p`, in order,
/// from zero), so both give the same bits.
#[cfg(target_arch = "x86_64")]
mod avx2;

#[cfg(test)]
mod tests;
