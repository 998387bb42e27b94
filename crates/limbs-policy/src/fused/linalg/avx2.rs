//! The AVX2 + FMA kernel (`Kernel::Avx2`): the same sums as the AVX-512 kernel, 8 wide.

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
                    (1, false, false) => unsafe { block::<$r, 1, false, false>(raw, i, j, last) },
                    (1, true, false) => unsafe { block::<$r, 1, true, false>(raw, i, j, last) },
                    (_, false, false) => unsafe { block::<$r, 2, false, false>(raw, i, j, last) },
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
