//! The AVX-512 kernel (`Kernel::Avx512`): 16-wide FMA products for the policies' small shapes.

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
