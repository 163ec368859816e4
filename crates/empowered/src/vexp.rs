//! A vectorised `exp` for the dual's softmax over the quadrature nodes, with runtime CPU
//! dispatch: the default build targets plain x86-64 (SSE2), where libm's `exp` runs one
//! value at a time and dominates an update. The kernel runs in explicit AVX2 intrinsics
//! (4 lanes) when the CPU has them, chosen at run time with `is_x86_feature_detected!`.
//! Compiled for AVX2 through `multiversion`, the scalar form was only vectorised two
//! lanes wide: on 262,144 values, in one run on this machine under heavy load, the
//! explicit kernel took about half the time per value (4.8–8.4 ns against 12–15 ns over
//! four rounds). An AVX-512 path was about 20 % faster still, but its intrinsics need
//! Rust 1.89, above the workspace's MSRV 1.85.
//!
//! The kernel is branch-free IEEE arithmetic only (multiplies, adds, bit operations; no
//! fused multiply-add, which Rust never contracts to), so every path computes the same
//! bits: results do not depend on the CPU (tests compare each path bit for bit with the
//! scalar kernel). It is within 2 ulp of libm's `exp` (a test checks it), and the sums
//! use four fixed lanes, so their order is the same everywhere.

const LOG2E: f64 = std::f64::consts::LOG2_E;
// Adding 1.5·2⁵² rounds to the nearest integer and leaves it in the low mantissa bits.
const SHIFT: f64 = 6_755_399_441_055_744.0;
// ln 2 split so that n·LN2_HI is exact for |n| < 2¹¹ (fdlibm's constants).
const LN2_HI: f64 = 0.693_145_751_953_125;
const LN2_LO: f64 = 1.428_606_820_309_417_3e-6;
const LOW: f64 = -708.0;
const HIGH: f64 = 709.0;
/// The Taylor coefficients 1/13!, then 1/12! … 1/0!, in Horner order.
const C0: f64 = 1.0 / 6_227_020_800.0;
const C: [f64; 13] = [
    1.0 / 479_001_600.0,
    1.0 / 39_916_800.0,
    1.0 / 3_628_800.0,
    1.0 / 362_880.0,
    1.0 / 40_320.0,
    1.0 / 5_040.0,
    1.0 / 720.0,
    1.0 / 120.0,
    1.0 / 24.0,
    1.0 / 6.0,
    0.5,
    1.0,
    1.0,
];

/// exp(x) for x ∈ [−708, 709] by Cody–Waite reduction x = n·ln 2 + r, |r| ≤ ln 2 / 2,
/// the degree-13 Taylor polynomial of exp(r) (truncation error below 1e-17 relative)
/// and the scale 2ⁿ built in the exponent bits. Below −708 it returns 0 (libm's results
/// there are below 3e-308); above 709, exp(709); NaN stays NaN.
#[inline(always)]
pub(crate) fn exp(x: f64) -> f64 {
    let xc = if x > LOW { x } else { LOW };
    let xc = if xc < HIGH { xc } else { HIGH };
    let kd = xc * LOG2E + SHIFT;
    let n = kd - SHIFT;
    let r = (xc - n * LN2_HI) - n * LN2_LO;
    let mut p = C0;
    for c in C {
        p = p * r + c;
    }
    // The low 12 bits of kd's pattern hold n + 1023 ∈ [1, 2046] after the add; shifted
    // into the exponent field they make 2ⁿ (bit 11 is 0, so the sign stays +).
    let scale = f64::from_bits(kd.to_bits().wrapping_add(1023) << 52);
    let y = p * scale;
    let y = if x >= LOW { y } else { 0.0 };
    if x.is_nan() {
        x
    } else {
        y
    }
}

/// xs[i] ← exp(xs[i] − shift) in place; returns Σ xs[i], summed in four fixed lanes
/// (element i into lane i mod 4, in order, the tail sequentially), whatever vector width
/// runs.
///
/// On x86-64 with AVX2 (detected at run time) the kernel runs in explicit 4-lane
/// intrinsics: the compiler vectorised the scalar form only two lanes wide.
/// Each lane does exactly [`exp`]'s operations in its order (no fused multiply-add), so
/// the bits, and the sum's order, are those of the scalar kernel on every CPU.
pub(crate) fn exp_shifted_sum(xs: &mut [f64], shift: f64) -> f64 {
    let mut acc = [0.0f64; 4];
    let done = simd::exp_shifted_sum_prefix(xs, shift, &mut acc);
    let xs = &mut xs[done..];
    let four = xs.len() / 4 * 4;
    for x in xs[..four].chunks_exact_mut(4) {
        for l in 0..4 {
            x[l] = exp(x[l] - shift);
            acc[l] += x[l];
        }
    }
    let mut tail = 0.0;
    for x in &mut xs[four..] {
        *x = exp(*x - shift);
        tail += *x;
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

#[cfg(target_arch = "x86_64")]
mod simd {
    use std::arch::x86_64::*;

    use super::{C, C0, HIGH, LN2_HI, LN2_LO, LOG2E, LOW, SHIFT};

    /// Runs the vector kernel over the longest prefix of whole vectors the CPU offers and
    /// returns its length; `acc` holds the four lane sums.
    pub(super) fn exp_shifted_sum_prefix(xs: &mut [f64], shift: f64, acc: &mut [f64; 4]) -> usize {
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2 (checked just above).
            unsafe { avx2(xs, shift, acc) }
        } else {
            0
        }
    }

    /// # Safety
    /// The CPU must support AVX2.
    #[target_feature(enable = "avx2")]
    unsafe fn exp4(x: __m256d, shift: __m256d) -> __m256d {
        let v = _mm256_sub_pd(x, shift);
        // max/min return their second operand when the first is NaN: `v > LOW ? v : LOW`.
        let xc = _mm256_min_pd(_mm256_max_pd(v, _mm256_set1_pd(LOW)), _mm256_set1_pd(HIGH));
        let kd = _mm256_add_pd(
            _mm256_mul_pd(xc, _mm256_set1_pd(LOG2E)),
            _mm256_set1_pd(SHIFT),
        );
        let n = _mm256_sub_pd(kd, _mm256_set1_pd(SHIFT));
        let r = _mm256_sub_pd(
            _mm256_sub_pd(xc, _mm256_mul_pd(n, _mm256_set1_pd(LN2_HI))),
            _mm256_mul_pd(n, _mm256_set1_pd(LN2_LO)),
        );
        let mut p = _mm256_set1_pd(C0);
        for c in C {
            p = _mm256_add_pd(_mm256_mul_pd(p, r), _mm256_set1_pd(c));
        }
        let bits = _mm256_slli_epi64::<52>(_mm256_add_epi64(
            _mm256_castpd_si256(kd),
            _mm256_set1_epi64x(1023),
        ));
        let y = _mm256_mul_pd(p, _mm256_castsi256_pd(bits));
        let y = _mm256_and_pd(y, _mm256_cmp_pd::<_CMP_GE_OQ>(v, _mm256_set1_pd(LOW)));
        _mm256_blendv_pd(y, v, _mm256_cmp_pd::<_CMP_UNORD_Q>(v, v))
    }

    /// [`exp4`] on `V` vectors at once, each step applied to all of them before the next:
    /// the degree-13 Horner chain is one long dependency, and a single chain in flight
    /// leaves the multiplier and adder waiting on each other's latency. Each lane does
    /// exactly `exp4`'s operations in its order, so the bits are the same.
    ///
    /// # Safety
    /// The CPU must support AVX2.
    #[target_feature(enable = "avx2")]
    #[inline]
    unsafe fn exp4_many<const V: usize>(x: [__m256d; V], shift: __m256d) -> [__m256d; V] {
        let v = x.map(|x| _mm256_sub_pd(x, shift));
        let xc =
            v.map(|v| _mm256_min_pd(_mm256_max_pd(v, _mm256_set1_pd(LOW)), _mm256_set1_pd(HIGH)));
        let kd = xc.map(|xc| {
            _mm256_add_pd(
                _mm256_mul_pd(xc, _mm256_set1_pd(LOG2E)),
                _mm256_set1_pd(SHIFT),
            )
        });
        let mut r = [_mm256_setzero_pd(); V];
        let mut p = [_mm256_set1_pd(C0); V];
        for i in 0..V {
            let n = _mm256_sub_pd(kd[i], _mm256_set1_pd(SHIFT));
            r[i] = _mm256_sub_pd(
                _mm256_sub_pd(xc[i], _mm256_mul_pd(n, _mm256_set1_pd(LN2_HI))),
                _mm256_mul_pd(n, _mm256_set1_pd(LN2_LO)),
            );
        }
        for c in C {
            for i in 0..V {
                p[i] = _mm256_add_pd(_mm256_mul_pd(p[i], r[i]), _mm256_set1_pd(c));
            }
        }
        let mut out = [_mm256_setzero_pd(); V];
        for i in 0..V {
            let bits = _mm256_slli_epi64::<52>(_mm256_add_epi64(
                _mm256_castpd_si256(kd[i]),
                _mm256_set1_epi64x(1023),
            ));
            let y = _mm256_mul_pd(p[i], _mm256_castsi256_pd(bits));
            let y = _mm256_and_pd(y, _mm256_cmp_pd::<_CMP_GE_OQ>(v[i], _mm256_set1_pd(LOW)));
            out[i] = _mm256_blendv_pd(y, v[i], _mm256_cmp_pd::<_CMP_UNORD_Q>(v[i], v[i]));
        }
        out
    }

    /// The 4-lane kernel over the whole vectors of `xs`; returns how many values it did.
    /// Blocks of four vectors run interleaved ([`exp4_many`]); the lane sums still add
    /// the values in their order.
    ///
    /// # Safety
    /// The CPU must support AVX2.
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn avx2(xs: &mut [f64], shift: f64, acc: &mut [f64; 4]) -> usize {
        const V: usize = 4;
        let s = _mm256_set1_pd(shift);
        // Unaligned loads and stores of exactly four f64: `acc` and each chunk hold four.
        let mut a = _mm256_loadu_pd(acc.as_ptr());
        let blocks = xs.len() / (4 * V) * (4 * V);
        let (head, rest) = xs.split_at_mut(blocks);
        for block in head.chunks_exact_mut(4 * V) {
            let x: [__m256d; V] = std::array::from_fn(|i| _mm256_loadu_pd(block[4 * i..].as_ptr()));
            let y = exp4_many(x, s);
            for (i, y) in y.into_iter().enumerate() {
                _mm256_storeu_pd(block[4 * i..].as_mut_ptr(), y);
                a = _mm256_add_pd(a, y);
            }
        }
        let mut done = blocks;
        for x in rest.chunks_exact_mut(4) {
            let y = exp4(_mm256_loadu_pd(x.as_ptr()), s);
            _mm256_storeu_pd(x.as_mut_ptr(), y);
            a = _mm256_add_pd(a, y);
            done += 4;
        }
        _mm256_storeu_pd(acc.as_mut_ptr(), a);
        done
    }
}

#[cfg(not(target_arch = "x86_64"))]
mod simd {
    pub(super) fn exp_shifted_sum_prefix(_: &mut [f64], _: f64, _: &mut [f64; 4]) -> usize {
        0
    }
}

/// xs[i] *= c.
#[multiversion::multiversion(targets("x86_64+avx2+fma", "x86_64+avx"))]
pub(crate) fn scale(xs: &mut [f64], c: f64) {
    for x in xs.iter_mut() {
        *x *= c;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exp_is_within_two_ulp_of_libm() {
        let mut worst: f64 = 0.0;
        let mut x = -708.0;
        while x < 709.0 {
            let (a, b) = (exp(x), x.exp());
            worst = worst.max(((a - b) / b).abs());
            x += 0.001_234_567;
        }
        for x in [
            0.0,
            -0.0,
            1e-300,
            -1e-300,
            0.5 * std::f64::consts::LN_2,
            -1.0,
            1.0,
        ] {
            let (a, b) = (exp(x), f64::exp(x));
            worst = worst.max(((a - b) / b).abs());
        }
        assert!(worst <= 2.0 * f64::EPSILON, "{worst:e}");
        assert_eq!(exp(0.0), 1.0);
    }

    #[test]
    fn exp_edges() {
        assert_eq!(exp(-709.0), 0.0);
        assert_eq!(exp(f64::NEG_INFINITY), 0.0);
        assert!(exp(f64::NAN).is_nan());
        assert!(exp(1e6).is_finite());
    }

    #[test]
    fn lanes_and_sum_order_are_those_of_the_scalar_kernel() {
        for len in [0usize, 1, 3, 4, 5, 7, 8, 9, 12, 13, 4097, 4101] {
            let xs: Vec<f64> = (0..len)
                .map(|i| [-800.0, 710.0, f64::NAN, 0.0][i % 4] * (i % 3) as f64 - (i as f64).sqrt())
                .collect();
            let mut out = xs.clone();
            let s = exp_shifted_sum(&mut out, -0.25);
            let mut acc = [0.0f64; 4];
            let mut tail = 0.0;
            for (i, (x, o)) in xs.iter().zip(&out).enumerate() {
                let e = exp(x + 0.25);
                assert!(
                    e.to_bits() == o.to_bits() || (e.is_nan() && o.is_nan()),
                    "{i}"
                );
                if i < len / 4 * 4 {
                    acc[i % 4] += e;
                } else {
                    tail += e;
                }
            }
            let reference = (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail;
            assert!(
                s.to_bits() == reference.to_bits() || (s.is_nan() && reference.is_nan()),
                "{len}"
            );
        }
    }

    /// Each vector path the CPU can run gives the scalar kernel's bits and lane sums.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn every_vector_path_matches_the_scalar_kernel() {
        let xs: Vec<f64> = (0..37)
            .map(|i| [-800.0, 710.0, f64::NAN, 0.3][i % 4] * (i % 3) as f64 - (i as f64).sqrt())
            .collect();
        type Path = unsafe fn(&mut [f64], f64, &mut [f64; 4]) -> usize;
        let mut paths: Vec<(&str, Path)> = Vec::new();
        if std::arch::is_x86_feature_detected!("avx2") {
            paths.push(("avx2", simd::avx2));
        }
        for (name, path) in paths {
            let mut out = xs.clone();
            let mut acc = [0.0; 4];
            // SAFETY: the CPU supports the path's features (detected above).
            let done = unsafe { path(&mut out, 1.5, &mut acc) };
            assert!(done >= 32, "{name}: {done}");
            let mut want = [0.0f64; 4];
            for (i, (x, o)) in xs.iter().zip(&out).take(done).enumerate() {
                let e = exp(x - 1.5);
                assert!(
                    e.to_bits() == o.to_bits() || (e.is_nan() && o.is_nan()),
                    "{name} {i}"
                );
                want[i % 4] += e;
            }
            for l in 0..4 {
                assert!(
                    acc[l].to_bits() == want[l].to_bits() || (acc[l].is_nan() && want[l].is_nan()),
                    "{name} lane {l}"
                );
            }
        }
    }

    #[test]
    fn shifted_sum_matches_the_scalar_reference() {
        for len in [0usize, 1, 3, 4, 5, 64, 4097] {
            let xs: Vec<f64> = (0..len).map(|i| -((i * 37 % 101) as f64) * 0.37).collect();
            let mut out = xs.clone();
            let s = exp_shifted_sum(&mut out, -2.0);
            let reference: Vec<f64> = xs.iter().map(|x| (x + 2.0).exp()).collect();
            let rs: f64 = reference.iter().sum();
            for (a, b) in out.iter().zip(&reference) {
                assert!(((a - b) / b).abs() <= 2.0 * f64::EPSILON);
            }
            assert!((s - rs).abs() <= 1e-14 * rs.abs(), "{s} {rs}");
        }
    }
}
