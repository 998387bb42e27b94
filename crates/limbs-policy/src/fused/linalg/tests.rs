//! Every kernel against a plain triple loop and against each other, bit for bit where they
//! promise it.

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
    let fma =
        |i: usize, j: usize| (0..k).fold(0.0f32, |acc, p| a[i * k + p].mul_add(b[p * n + j], acc));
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
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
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
