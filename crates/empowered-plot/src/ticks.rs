//! Axis ticks: where they go and how their labels read. Pure functions of numbers, kept
//! apart from the drawing code.

/// At most `max` evenly spaced ticks at multiples of 1, 2 or 5 × 10^e inside `r` (the
/// finest such step that fits), each computed as an integer multiple of the step, so none
/// is lost to accumulated rounding.
pub(crate) fn nice_ticks(r: [f64; 2], max: usize) -> Vec<f64> {
    let [lo, hi] = r;
    let span = hi - lo;
    if max == 0 || !(span.is_finite() && span > 0.0) {
        return Vec::new();
    }
    let mut e = (span / max as f64).log10().floor() as i32 - 1;
    loop {
        for m in [1i64, 2, 5] {
            // step = m·10^e, kept as an exact integer over a power of ten for e < 0.
            let (num, den) = if e >= 0 {
                (m as f64 * 10f64.powi(e), 1.0)
            } else {
                (m as f64, 10f64.powi(-e))
            };
            let step = num / den;
            if !(step.is_finite() && step > 0.0) {
                return Vec::new();
            }
            let k0 = (lo / step - 1e-9).ceil();
            let k1 = (hi / step + 1e-9).floor();
            if !(k0.is_finite() && k1.is_finite()) {
                return Vec::new();
            }
            if k1 - k0 + 1.0 <= max as f64 {
                return (k0 as i64..=k1 as i64)
                    .map(|k| (k as f64 * num / den).clamp(lo, hi))
                    .collect();
            }
        }
        e += 1;
    }
}

/// One light grid line halfway between neighbouring ticks (and beyond the end ticks,
/// where that is inside `r`).
pub(crate) fn light_ticks(ticks: &[f64], r: [f64; 2]) -> Vec<f64> {
    let Some(step) = ticks.get(1).zip(ticks.first()).map(|(b, a)| b - a) else {
        return Vec::new();
    };
    let first = ticks[0] - 0.5 * step;
    (0..=ticks.len())
        .map(|i| first + i as f64 * step)
        .filter(|v| *v > r[0] && *v < r[1])
        .collect()
}

/// A short tick label: plain for moderate magnitudes, scientific otherwise.
pub(crate) fn fmt_tick(v: &f64) -> String {
    let v = *v;
    let a = v.abs();
    if a == 0.0 || (a < 1e-12) {
        return "0".to_string();
    }
    if !(1e-3..1e5).contains(&a) {
        let s = format!("{v:.1e}");
        return s.replace(".0e", "e");
    }
    let decimals = if a >= 100.0 {
        0
    } else if a >= 10.0 {
        1
    } else if a >= 1.0 {
        2
    } else {
        3
    };
    let s = format!("{v:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// Rounds to two significant digits.
pub(crate) fn round_sig2(v: f64) -> f64 {
    if v == 0.0 || !v.is_finite() {
        return v;
    }
    let e = v.abs().log10().floor() as i32 - 1;
    let f = 10f64.powi(e);
    (v / f).round() * f
}

/// A tick label of a logarithmic axis: `-1e4`, `-3.2e3`, `250`.
pub(crate) fn fmt_log_tick(v: f64) -> String {
    let v = round_sig2(v);
    if v.abs() < 1000.0 {
        return fmt_tick(&v);
    }
    let e = v.abs().log10().floor() as i32;
    let m = v / 10f64.powi(e);
    let m = (m * 10.0).round() / 10.0;
    if (m.abs() - m.abs().round()).abs() < 1e-9 {
        format!("{m:.0}e{e}")
    } else {
        format!("{m:.1}e{e}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nice_ticks_keep_the_last_tick() {
        // Figure 5.8's speed axis: plotters' own generator lost 6.2.
        let t = nice_ticks([4.82, 6.34], 7);
        assert_eq!(t, vec![5.0, 5.2, 5.4, 5.6, 5.8, 6.0, 6.2]);
        assert_eq!(
            nice_ticks([0.0, 1.0], 7),
            vec![0.0, 0.2, 0.4, 0.6, 0.8, 1.0]
        );
        assert_eq!(nice_ticks([-0.6, 4.6], 5), vec![0.0, 1.0, 2.0, 3.0, 4.0]);
        assert_eq!(nice_ticks([-3.2e6, 0.0], 4), vec![-3e6, -2e6, -1e6, 0.0]);
        assert_eq!(
            nice_ticks([1.0, 100.0], 7),
            vec![20.0, 40.0, 60.0, 80.0, 100.0]
        );
        for (lo, hi) in [
            (-1e-9, 3e-9),
            (0.1, 0.7),
            (-37.0, 1.0),
            (1e5, 1.7e5),
            (0.3, 0.31),
        ] {
            for max in 2..=9 {
                let t = nice_ticks([lo, hi], max);
                assert!(!t.is_empty() && t.len() <= max, "{lo} {hi} {max}: {t:?}");
                assert!(t.iter().all(|v| *v >= lo && *v <= hi), "{t:?}");
                assert!(t.windows(2).all(|w| w[1] > w[0]));
            }
        }
        assert!(nice_ticks([1.0, 1.0], 7).is_empty());
        let huge = nice_ticks([-f64::MAX, f64::MAX], 7);
        assert!(huge.iter().all(|v| v.is_finite()), "{huge:?}");
        assert!(nice_ticks([0.0, 1.0], 0).is_empty());
        let light = light_ticks(&[0.0, 1.0, 2.0], [-0.6, 2.2]);
        assert_eq!(light, vec![-0.5, 0.5, 1.5]);
    }

    #[test]
    fn tick_labels_are_short() {
        assert_eq!(fmt_tick(&0.0), "0");
        assert_eq!(fmt_tick(&-150.0), "-150");
        assert_eq!(fmt_tick(&2.5), "2.5");
        assert_eq!(fmt_tick(&0.125), "0.125");
        assert_eq!(fmt_tick(&-1e6), "-1e6");
        assert_eq!(fmt_tick(&2.5e-5), "2.5e-5");
    }

    #[test]
    fn log_tick_labels_round_to_two_digits() {
        assert_eq!(fmt_log_tick(-9999.0), "-1e4");
        assert_eq!(fmt_log_tick(-999_999.0), "-1e6");
        assert_eq!(fmt_log_tick(-3161.0), "-3.2e3");
        assert_eq!(fmt_log_tick(-99.0), "-99");
        assert_eq!(fmt_log_tick(-2000.0), "-2e3");
        assert_eq!(fmt_log_tick(0.0), "0");
    }
}
