//! Learning curves: mean ± std of metrics over iterations (Figs 5.1 and 5.5).

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::clip;
use crate::error::{check_finite, check_panel_size, check_range};
use crate::render::{
    auto_columns, pad_range, panel_chart, write_scene, Axes, Bounds, DrawResult, Layout, Legend,
    Scene, Swatch, Written,
};
use crate::style::{palette, Rgb};
use crate::ticks::{fmt_log_tick, fmt_tick};
use crate::PlotError;

/// One line of a learning-curve panel: the mean over trials and its standard deviation.
#[derive(Debug, Clone, PartialEq)]
pub struct CurveSeries {
    /// Legend label (an algorithm or β setting). Series with the same label in several
    /// panels share one legend entry.
    pub label: String,
    /// Abscissae; empty means iterations `1, 2, …, mean.len()`. Else as long as `mean`.
    pub x: Vec<f64>,
    /// Mean over trials, one value per iteration.
    pub mean: Vec<f64>,
    /// Standard deviation over trials for the shaded band `mean ± std`; empty for no
    /// band. Else as long as `mean`.
    pub std: Vec<f64>,
    /// Colour; `None` is [`palette`]`(index of the series in its panel)`.
    pub color: Option<Rgb>,
}

impl CurveSeries {
    /// A series without band, at iterations `1..=mean.len()`, in the palette colour.
    pub fn new(label: impl Into<String>, mean: Vec<f64>) -> Self {
        CurveSeries {
            label: label.into(),
            x: Vec::new(),
            mean,
            std: Vec::new(),
            color: None,
        }
    }

    /// Sets the standard deviation for the `mean ± std` band.
    pub fn with_std(mut self, std: Vec<f64>) -> Self {
        self.std = std;
        self
    }

    /// Sets the abscissae.
    pub fn with_x(mut self, x: Vec<f64>) -> Self {
        self.x = x;
        self
    }

    /// Sets the colour.
    pub fn with_color(mut self, color: Rgb) -> Self {
        self.color = Some(color);
        self
    }
}

/// How the y axis of a curve panel maps values.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum YScale {
    /// Linear.
    #[default]
    Linear,
    /// Symmetric log: `y / linthresh` for |y| ≤ linthresh and
    /// `sign(y) · (1 + log10(|y| / linthresh))` beyond, so that whole ticks sit at
    /// ±linthresh·10^k (exact decades when `linthresh` is a power of ten). Tick labels
    /// show the original values. Suits rewards spanning −1e6 … −1e3. `linthresh` must be
    /// finite and > 0.
    SymLog {
        /// Where the scale turns from linear to logarithmic.
        linthresh: f64,
    },
}

impl YScale {
    fn forward(self, y: f64) -> f64 {
        match self {
            YScale::Linear => y,
            YScale::SymLog { linthresh } => {
                let a = y.abs() / linthresh;
                if a <= 1.0 {
                    y / linthresh
                } else {
                    y.signum() * (1.0 + a.log10())
                }
            }
        }
    }

    fn inverse(self, t: f64) -> f64 {
        match self {
            YScale::Linear => t,
            YScale::SymLog { linthresh } => {
                if t.abs() <= 1.0 {
                    t * linthresh
                } else {
                    t.signum() * linthresh * 10f64.powf(t.abs() - 1.0)
                }
            }
        }
    }
}

/// One panel of [`LearningCurves`]: a metric such as outcome entropy or reward.
#[derive(Debug, Clone, PartialEq)]
pub struct CurvePanel {
    /// Panel title, e.g. `"Outcome entropy"`.
    pub title: String,
    /// x-axis label; [`CurvePanel::new`] sets `"iteration"`.
    pub x_label: String,
    /// y-axis label with unit, e.g. `"reward"` or `"entropy [nats]"`.
    pub y_label: String,
    /// y scale.
    pub y_scale: YScale,
    /// Fixed y range in data units (`[min, max]`, min < max); `None` fits the data.
    pub y_range: Option<[f64; 2]>,
    /// The series, one per algorithm or setting.
    pub series: Vec<CurveSeries>,
}

impl CurvePanel {
    /// A linear panel over iterations with an automatic y range.
    pub fn new(
        title: impl Into<String>,
        y_label: impl Into<String>,
        series: Vec<CurveSeries>,
    ) -> Self {
        CurvePanel {
            title: title.into(),
            x_label: "iteration".to_string(),
            y_label: y_label.into(),
            y_scale: YScale::Linear,
            y_range: None,
            series,
        }
    }

    /// Uses [`YScale::SymLog`] with the given threshold.
    pub fn symlog(mut self, linthresh: f64) -> Self {
        self.y_scale = YScale::SymLog { linthresh };
        self
    }

    /// Fixes the y range (data units).
    pub fn with_y_range(mut self, min: f64, max: f64) -> Self {
        self.y_range = Some([min, max]);
        self
    }
}

/// Panels of learning curves side by side with a shared legend below (Figs 5.1, 5.5).
#[derive(Debug, Clone, PartialEq)]
pub struct LearningCurves {
    /// Figure title above all panels; `None` for none.
    pub title: Option<String>,
    /// The panels, left to right, then wrapping.
    pub panels: Vec<CurvePanel>,
    /// Panels per row; 0 puts all panels in one row.
    pub columns: usize,
    /// Size of one panel in pixels `[width, height]` (150..=4000 × 120..=4000).
    pub panel_size: [u32; 2],
}

impl LearningCurves {
    /// Panels in one row, 460 × 360 px each, no title.
    pub fn new(panels: Vec<CurvePanel>) -> Self {
        LearningCurves {
            title: None,
            panels,
            columns: 0,
            panel_size: [460, 360],
        }
    }

    /// Sets the figure title.
    pub fn with_title(mut self, title: impl Into<String>) -> Self {
        self.title = Some(title.into());
        self
    }
}

struct PreparedSeries {
    color: Rgb,
    /// (x, transformed mean, transformed lower, transformed upper)
    rows: Vec<(f64, f64, f64, f64)>,
    band: bool,
}

struct PreparedPanel<'a> {
    panel: &'a CurvePanel,
    series: Vec<PreparedSeries>,
    x: [f64; 2],
    y: [f64; 2],
}

struct CurvesScene<'a> {
    layout: Layout,
    panels: Vec<PreparedPanel<'a>>,
}

/// Draws panels of learning curves: per series the mean as a line and `mean ± std`
/// as a shaded band, one legend for all panels below them.
///
/// Writes `stem.png` and `stem.svg`. Non-finite means break the line; a non-finite
/// std drops the band at that point. See the [crate docs](crate) for the errors.
///
/// ```
/// use empowered_plot::{learning_curves, CurvePanel, CurveSeries, LearningCurves};
/// let dir = tempfile::tempdir()?;
/// let h: Vec<f64> = (0..50).map(|i| -(i as f64) * 0.2).collect();
/// let fig = LearningCurves::new(vec![CurvePanel::new(
///     "Outcome entropy",
///     "entropy [nats]",
///     vec![CurveSeries::new("β = 100", h.clone()).with_std(vec![0.3; 50])],
/// )]);
/// learning_curves(&fig, dir.path().join("curves"))?;
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn learning_curves(fig: &LearningCurves, stem: impl AsRef<Path>) -> Result<Written, PlotError> {
    check_panel_size("learning_curves: panel_size", fig.panel_size)?;
    if fig.panels.is_empty() {
        return Err(PlotError::empty("learning_curves: panels"));
    }
    let mut legend = Legend::default();
    let mut panels = Vec::with_capacity(fig.panels.len());
    let mut any = false;
    for (p, panel) in fig.panels.iter().enumerate() {
        let ctx = format!("learning_curves: panel {p} ({:?})", panel.title);
        if let YScale::SymLog { linthresh } = panel.y_scale {
            check_finite(&format!("{ctx}: linthresh"), &[linthresh])?;
            if linthresh <= 0.0 {
                return Err(PlotError::invalid(
                    format!("{ctx}: linthresh"),
                    format!("{linthresh}; use a threshold > 0"),
                ));
            }
        }
        check_range(&format!("{ctx}: y_range"), panel.y_range)?;
        let scale = panel.y_scale;
        let mut bounds = Bounds::empty();
        let mut series = Vec::with_capacity(panel.series.len());
        for (i, s) in panel.series.iter().enumerate() {
            let n = s.mean.len();
            for (name, v) in [("std", &s.std), ("x", &s.x)] {
                if !v.is_empty() && v.len() != n {
                    return Err(PlotError::LengthMismatch {
                        what: format!("{ctx}: series {:?}: {name} vs mean", s.label),
                        expected: n,
                        found: v.len(),
                    });
                }
            }
            let color = s.color.unwrap_or_else(|| palette(i));
            let band = !s.std.is_empty();
            legend.add(
                &s.label,
                color,
                if band { Swatch::Band } else { Swatch::Line },
            );
            let rows: Vec<_> = (0..n)
                .map(|k| {
                    let x = if s.x.is_empty() {
                        (k + 1) as f64
                    } else {
                        s.x[k]
                    };
                    let m = s.mean[k];
                    let sd = if band { s.std[k].abs() } else { f64::NAN };
                    (
                        x,
                        scale.forward(m),
                        scale.forward(m - sd),
                        scale.forward(m + sd),
                    )
                })
                .collect();
            for &(x, m, lo, hi) in &rows {
                if x.is_finite() && m.is_finite() {
                    any = true;
                    bounds.include(x, m);
                    if lo.is_finite() && hi.is_finite() {
                        bounds.include_y(lo);
                        bounds.include_y(hi);
                    }
                }
            }
            series.push(PreparedSeries { color, rows, band });
        }
        let padded = bounds.padded(0.04);
        let x = if bounds.is_empty() {
            [0.0, 1.0]
        } else {
            pad_range(bounds.x, 0.0)
        };
        let y = match panel.y_range {
            Some(r) => [scale.forward(r[0]), scale.forward(r[1])],
            None => padded.y,
        };
        panels.push(PreparedPanel {
            panel,
            series,
            x,
            y,
        });
    }
    if !any {
        return Err(PlotError::empty(
            "learning_curves: no finite mean value in any series",
        ));
    }
    let cols = if fig.columns == 0 {
        fig.panels.len()
    } else {
        auto_columns(fig.panels.len(), fig.columns)
    };
    let layout = Layout::new(
        fig.panels.len(),
        cols,
        fig.panel_size,
        fig.title.as_deref(),
        legend.entries,
    );
    write_scene(&CurvesScene { layout, panels }, stem.as_ref())
}

impl Scene for CurvesScene<'_> {
    fn size(&self) -> (u32, u32) {
        self.layout.size()
    }

    fn ranges(&self) -> Vec<[f64; 2]> {
        self.panels.iter().flat_map(|p| [p.x, p.y]).collect()
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        let cells = self.layout.split(root)?;
        for (cell, p) in cells.iter().zip(&self.panels) {
            let scale = p.panel.y_scale;
            // On a symlog axis spanning two or more decades only whole decades are
            // labelled; the other grid lines stay unlabelled.
            let decades = matches!(scale, YScale::SymLog { .. }) && p.y[1] - p.y[0] >= 2.0;
            let fmt = move |t: &f64| match scale {
                YScale::Linear => fmt_tick(t),
                YScale::SymLog { .. } if decades && (t - t.round()).abs() > 1e-6 => String::new(),
                YScale::SymLog { .. } => fmt_log_tick(scale.inverse(*t)),
            };
            let axes = Axes {
                x: p.x,
                y: p.y,
                x_desc: &p.panel.x_label,
                y_desc: &p.panel.y_label,
                equal_aspect: false,
                y_fmt: Some(&fmt),
                mesh: true,
                y_labels: None,
                y_label_area: None,
            };
            let mut chart = panel_chart(cell, &p.panel.title, &axes)?;
            for s in p.series.iter().filter(|s| s.band) {
                let ok = |r: &(f64, f64, f64, f64)| {
                    r.0.is_finite() && r.2.is_finite() && r.3.is_finite()
                };
                let mut start = 0;
                while start < s.rows.len() {
                    if !ok(&s.rows[start]) {
                        start += 1;
                        continue;
                    }
                    let end = (start..s.rows.len())
                        .find(|&k| !ok(&s.rows[k]))
                        .unwrap_or(s.rows.len());
                    let rows = &s.rows[start..end];
                    let mut poly: Vec<(f64, f64)> = rows.iter().map(|r| (r.0, r.3)).collect();
                    poly.extend(rows.iter().rev().map(|r| (r.0, r.2)));
                    clip::polygon(&mut chart, &poly, s.color.rgb().mix(0.18).filled())?;
                    start = end;
                }
            }
            for s in &p.series {
                let pts = s.rows.iter().map(|r| (r.0, r.1));
                clip::line(&mut chart, pts, s.color.rgb().stroke_width(2))?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn symlog_round_trips_and_compresses_magnitudes() {
        let s = YScale::SymLog { linthresh: 1.0 };
        for y in [-1e6, -1234.5, -1.0, 0.0, 0.5, 42.0] {
            assert!((s.inverse(s.forward(y)) - y).abs() <= 1e-9 * y.abs().max(1.0));
        }
        // Whole ticks are decades: −1000 sits at −(1 + 3).
        assert!((s.forward(-1000.0) + 4.0).abs() < 1e-12);
        assert!((s.inverse(-4.0) + 1000.0).abs() < 1e-9);
        // Linear inside ±linthresh, continuous at the threshold.
        assert!((s.forward(0.5) - 0.5).abs() < 1e-15 && (s.forward(1.0) - 1.0).abs() < 1e-15);
        assert_eq!(YScale::Linear.forward(-7.0), -7.0);
    }
}
