//! The Gram matrix Σ_m a_m a_mᵀ of S short columns (k ≤ a few dozen): the outcome part of
//! the dual's Hessian, the largest cost of an update on a refined grid.
//!
//! Why not a gemm: `matrixmultiply` packs both operands (here the same k×S panel twice)
//! before its kernel runs, and computes the whole k×k product. For k = 20 and S ≈ 3,000
//! nodes the packing took about 17 % of a refined table-tennis update and the kernel 44 %
//! (perf, 2026-12-22). This kernel reads the panel in place, in chunks that stay in L1,
//! and computes only the 4×4 blocks on and below the diagonal (240 of 400 products for
//! k = 20).
//!
//! Every entry is summed chunk by chunk: within a chunk of columns one fused multiply-add
//! chain in column order, s ← fma(a_im, a_jm, s), then the chunks' sums added in order.
//! The AVX2 + FMA path and the portable one (`f64::mul_add`, exact on every CPU) do the
//! same operations, so the result is the same to the bit on every machine, and (i, j)
//! equals (j, i). The chunked sum is also the more accurate one: with one chain over all
//! columns, the update's weights moved about three times more under a 2-ulp change of its
//! exponentials (the test `vectorised_kernels_leave_the_weights_within_1e9`, with one
//! reward moved by one ulp in each of ten runs: median 8·10⁻¹⁰ against 2·10⁻¹⁰ with the
//! chunks and 2.3·10⁻¹⁰ with `matrixmultiply`).

use nalgebra::DMatrix;

/// Columns per chunk: 128 columns of up to 24 features (24 KB) stay in a 32 KB L1.
const CHUNK_BYTES: usize = 24 * 1024;

/// out = Σ_m a_m a_mᵀ for the s columns a_m = a[m·ld .. m·ld + k] (column-major with
/// leading dimension `ld`, a multiple of 4 at least k, the padding zero).
///
/// # Panics
///
/// If `ld` is not a multiple of 4 at least k, `a` is shorter than ld·s or `out` is not
/// k×k (callers in this crate size them).
pub(crate) fn gram_into(a: &[f64], ld: usize, k: usize, s: usize, out: &mut DMatrix<f64>) {
    assert!(
        ld % 4 == 0 && ld >= k && a.len() >= ld * s,
        "gram_into: layout"
    );
    assert_eq!(out.shape(), (k, k), "gram_into: output shape");
    let mut acc = vec![0.0; ld * ld];
    let chunk = (CHUNK_BYTES / (8 * ld.max(4))).max(1);
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
        // SAFETY: the CPU supports AVX2 and FMA (checked just above); the layout was
        // checked on entry.
        unsafe { simd::lower_blocks(a, ld, s, chunk, &mut acc) };
        mirror(&acc, ld, k, out);
        return;
    }
    portable_lower_blocks(a, ld, s, chunk, &mut acc);
    mirror(&acc, ld, k, out);
}

/// The same products as the SIMD path, entry by entry (row-major ld×ld, blocks on and
/// below the diagonal).
fn portable_lower_blocks(a: &[f64], ld: usize, s: usize, chunk: usize, acc: &mut [f64]) {
    for i0 in (0..ld).step_by(4) {
        for j0 in (0..=i0).step_by(4) {
            for i in i0..i0 + 4 {
                for j in j0..j0 + 4 {
                    let mut total = 0.0f64;
                    for block in a[..ld * s].chunks(ld * chunk) {
                        let mut v = 0.0f64;
                        for col in block.chunks_exact(ld) {
                            v = col[i].mul_add(col[j], v);
                        }
                        total += v;
                    }
                    acc[i * ld + j] = total;
                }
            }
        }
    }
}

/// Copies the lower triangle of the row-major ld×ld `acc` into both triangles of `out`.
fn mirror(acc: &[f64], ld: usize, k: usize, out: &mut DMatrix<f64>) {
    for i in 0..k {
        for j in 0..=i {
            let v = acc[i * ld + j];
            out[(i, j)] = v;
            out[(j, i)] = v;
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod simd {
    use std::arch::x86_64::*;

    /// The 4×4 blocks (i0, j0), j0 ≤ i0, of Σ_m a_m a_mᵀ into the row-major ld×ld `acc`
    /// (zero on entry): two blocks of a block row at a time (8 accumulators), over the
    /// columns in chunks of `chunk`, so that each chunk is read from L1 by every pass.
    ///
    /// # Safety
    /// The CPU must support AVX2 and FMA; ld % 4 == 0, a.len() ≥ ld·s, acc.len() = ld².
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn lower_blocks(
        a: &[f64],
        ld: usize,
        s: usize,
        chunk: usize,
        acc: &mut [f64],
    ) {
        let pa = a.as_ptr();
        let pc = acc.as_mut_ptr();
        let mut start = 0;
        while start < s {
            let end = (start + chunk).min(s);
            for i0 in (0..ld).step_by(4) {
                let mut j0 = 0;
                while j0 <= i0 {
                    let pair = j0 + 4 <= i0;
                    let mut c = [_mm256_setzero_pd(); 8];
                    if pair {
                        for m in start..end {
                            let col = pa.add(m * ld);
                            let x0 = _mm256_loadu_pd(col.add(j0));
                            let x1 = _mm256_loadu_pd(col.add(j0 + 4));
                            for r in 0..4 {
                                let b = _mm256_broadcast_sd(&*col.add(i0 + r));
                                c[r] = _mm256_fmadd_pd(b, x0, c[r]);
                                c[4 + r] = _mm256_fmadd_pd(b, x1, c[4 + r]);
                            }
                        }
                    } else {
                        for m in start..end {
                            let col = pa.add(m * ld);
                            let x0 = _mm256_loadu_pd(col.add(j0));
                            for (r, slot) in c.iter_mut().take(4).enumerate() {
                                let b = _mm256_broadcast_sd(&*col.add(i0 + r));
                                *slot = _mm256_fmadd_pd(b, x0, *slot);
                            }
                        }
                    }
                    for (r, slot) in c.iter().take(4).enumerate() {
                        let q = pc.add((i0 + r) * ld + j0);
                        _mm256_storeu_pd(q, _mm256_add_pd(_mm256_loadu_pd(q), *slot));
                    }
                    if pair {
                        for r in 0..4 {
                            let q = pc.add((i0 + r) * ld + j0 + 4);
                            _mm256_storeu_pd(q, _mm256_add_pd(_mm256_loadu_pd(q), c[4 + r]));
                        }
                        j0 += 8;
                    } else {
                        j0 += 4;
                    }
                }
            }
            start = end;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn panel(k: usize, ld: usize, s: usize) -> Vec<f64> {
        let mut a = vec![0.0; ld * s];
        for m in 0..s {
            for i in 0..k {
                let t = (m * k + i) as f64;
                a[m * ld + i] = (0.731 * t).sin() * (1.0 + (i % 7) as f64 * 1e-3);
            }
        }
        a
    }

    #[test]
    fn every_path_gives_the_same_bits_and_the_gemm_to_rounding() {
        for (k, s) in [
            (20, 3150),
            (20, 1024),
            (20, 7),
            (14, 300),
            (13, 300),
            (30, 999),
            (1, 5),
            (3, 0),
        ] {
            let ld = usize::div_ceil(k, 4) * 4;
            let a = panel(k, ld, s);
            let mut fast = DMatrix::zeros(k, k);
            gram_into(&a, ld, k, s, &mut fast);
            let mut acc = vec![0.0; ld * ld];
            let chunk = (CHUNK_BYTES / (8 * ld.max(4))).max(1);
            portable_lower_blocks(&a, ld, s, chunk, &mut acc);
            let mut slow = DMatrix::zeros(k, k);
            mirror(&acc, ld, k, &mut slow);
            let bits = |m: &DMatrix<f64>| m.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&fast), bits(&slow), "k = {k}, S = {s}");
            assert_eq!(fast, fast.transpose());
            // Against nalgebra's product of the unpadded panel.
            let dense = DMatrix::from_fn(k, s, |i, m| a[m * ld + i]);
            let full = &dense * dense.transpose();
            let scale = full.amax().max(1.0);
            assert!(
                (&fast - &full).amax() <= 1e-13 * scale * (s as f64).max(1.0).sqrt(),
                "k = {k}, S = {s}"
            );
        }
    }
}
