//! 1-D outcomes per setting as histograms or a strip plot (Fig 5.8).

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::clip;
use crate::error::{check_finite, check_panel_size, check_range};
use crate::render::{
    pad_range, panel_chart, text_width, write_scene, Axes, DrawResult, Layout, Legend, Scene,
    Swatch, Written, TICK_SIZE,
};
use crate::style::{palette, Rgb};
use crate::PlotError;

/// The values of one setting in [`Distributions`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ValueGroup {
    /// Setting label, e.g. `"β = 10"`.
    pub label: String,
    /// The values (e.g. impact speeds); non-finite values are skipped.
    pub values: Vec<f64>,
    /// Colour; `None` is [`palette`]`(group index)`.
    pub color: Option<Rgb>,
}

/// How [`strip_or_histogram`] draws the groups.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DistributionStyle {
    /// One histogram panel per group, stacked, over shared bins.
    Histogram {
        /// Number of bins over the value range (1..=500).
        bins: usize,
    },
    /// One panel with a row per group: every value as a jittered dot and the group
    /// mean as a black bar. The jitter is deterministic.
    Strip,
}

/// 1-D outcome values per setting (Fig 5.8).
#[derive(Debug, Clone, PartialEq)]
pub struct Distributions {
    /// Figure title; `None` for none.
    pub title: Option<String>,
    /// One group per setting.
    pub groups: Vec<ValueGroup>,
    /// Value-axis label with unit, e.g. `"impact speed [m/s]"`.
    pub value_label: String,
    /// Histograms or a strip plot.
    pub style: DistributionStyle,
    /// Fixed value range; `None` fits the data.
    pub value_range: Option<[f64; 2]>,
    /// A reference value drawn as a red vertical line (e.g. a target speed).
    pub target: Option<f64>,
    /// For histograms the size of one panel; for the strip plot its width and the
    /// height per group (the plot is at least 220 px high).
    pub panel_size: [u32; 2],
}

impl Distributions {
    /// A strip plot, 640 px wide with 70 px per group.
    pub fn strip(groups: Vec<ValueGroup>, value_label: impl Into<String>) -> Self {
        Distributions {
            title: None,
            groups,
            value_label: value_label.into(),
            style: DistributionStyle::Strip,
            value_range: None,
            target: None,
            panel_size: [640, 120],
        }
    }

    /// Stacked histograms with `bins` bins, 640 × 200 px per panel.
    pub fn histogram(groups: Vec<ValueGroup>, value_label: impl Into<String>, bins: usize) -> Self {
        Distributions {
            title: None,
            groups,
            value_label: value_label.into(),
            style: DistributionStyle::Histogram { bins },
            value_range: None,
            target: None,
            panel_size: [640, 200],
        }
    }

    /// Sets the figure title.
    pub fn with_title(mut self, title: impl Into<String>) -> Self {
        self.title = Some(title.into());
        self
    }
}

struct DistScene<'a> {
    fig: &'a Distributions,
    layout: Layout,
    range: [f64; 2],
}

const STRIP_ROW_H: u32 = 70;

/// Draws 1-D values per setting as stacked histograms or as one strip plot.
///
/// Writes `stem.png` and `stem.svg`. See the [crate docs](crate) for the errors.
///
/// ```
/// use empowered_plot::{strip_or_histogram, Distributions, ValueGroup};
/// let dir = tempfile::tempdir()?;
/// let g = ValueGroup { label: "REPS".into(), values: vec![4.1, 4.2, 4.15], color: None };
/// strip_or_histogram(&Distributions::strip(vec![g.clone()], "impact speed [m/s]"), dir.path().join("strip"))?;
/// strip_or_histogram(&Distributions::histogram(vec![g], "impact speed [m/s]", 20), dir.path().join("hist"))?;
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn strip_or_histogram(
    fig: &Distributions,
    stem: impl AsRef<Path>,
) -> Result<Written, PlotError> {
    check_range("strip_or_histogram: value_range", fig.value_range)?;
    if let Some(t) = fig.target {
        check_finite("strip_or_histogram: target", &[t])?;
    }
    if fig.groups.is_empty() {
        return Err(PlotError::empty("strip_or_histogram: groups"));
    }
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for v in fig
        .groups
        .iter()
        .flat_map(|g| &g.values)
        .filter(|v| v.is_finite())
    {
        lo = lo.min(*v);
        hi = hi.max(*v);
    }
    if lo > hi {
        return Err(PlotError::empty(
            "strip_or_histogram: no finite value in any group",
        ));
    }
    if let Some(t) = fig.target {
        lo = lo.min(t);
        hi = hi.max(t);
    }
    let range = fig.value_range.unwrap_or_else(|| pad_range([lo, hi], 0.05));
    let mut legend = Legend::default();
    if fig.style == DistributionStyle::Strip {
        legend.add("group mean", Rgb::BLACK, Swatch::Line);
    }
    if fig.target.is_some() {
        legend.add("target", Rgb::TARGET, Swatch::Line);
    }
    let layout = match fig.style {
        DistributionStyle::Histogram { bins } => {
            if !(1..=500).contains(&bins) {
                return Err(PlotError::invalid(
                    "strip_or_histogram: bins",
                    format!("{bins}; use 1..=500 bins"),
                ));
            }
            check_panel_size("strip_or_histogram: panel_size", fig.panel_size)?;
            Layout::new(
                fig.groups.len(),
                1,
                fig.panel_size,
                fig.title.as_deref(),
                legend.entries,
            )
        }
        DistributionStyle::Strip => {
            let h = (STRIP_ROW_H * fig.groups.len() as u32 + 110).max(220);
            check_panel_size("strip_or_histogram: panel_size", [fig.panel_size[0], h])?;
            Layout::new(
                1,
                1,
                [fig.panel_size[0], h],
                fig.title.as_deref(),
                legend.entries,
            )
        }
    };
    write_scene(&DistScene { fig, layout, range }, stem.as_ref())
}

/// A deterministic jitter in [-1, 1] from an index (splitmix64).
fn jitter(i: usize, j: usize) -> f64 {
    let mut z = (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (j as u64).wrapping_add(0xD1B5_4A32_D192_ED03);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
}

impl Scene for DistScene<'_> {
    fn size(&self) -> (u32, u32) {
        self.layout.size()
    }

    fn ranges(&self) -> Vec<[f64; 2]> {
        vec![self.range]
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        let cells = self.layout.split(root)?;
        let [lo, hi] = self.range;
        match self.fig.style {
            DistributionStyle::Histogram { bins } => {
                let width = (hi - lo) / bins as f64;
                let counts: Vec<Vec<usize>> = self
                    .fig
                    .groups
                    .iter()
                    .map(|g| {
                        let mut c = vec![0usize; bins];
                        for &v in g
                            .values
                            .iter()
                            .filter(|v| v.is_finite() && **v >= lo && **v <= hi)
                        {
                            let k = (((v - lo) / width) as usize).min(bins - 1);
                            c[k] += 1;
                        }
                        c
                    })
                    .collect();
                let top = counts.iter().flatten().copied().max().unwrap_or(1).max(1) as f64;
                for (i, (cell, g)) in cells.iter().zip(&self.fig.groups).enumerate() {
                    let axes = Axes {
                        x: self.range,
                        y: [0.0, top * 1.1],
                        x_desc: if i + 1 == counts.len() {
                            &self.fig.value_label
                        } else {
                            ""
                        },
                        y_desc: "count",
                        equal_aspect: false,
                        y_fmt: None,
                        mesh: true,
                        y_labels: None,
                        y_label_area: None,
                    };
                    let mut chart = panel_chart(cell, &g.label, &axes)?;
                    let color = g.color.unwrap_or_else(|| palette(i)).rgb();
                    chart.draw_series(counts[i].iter().enumerate().filter(|(_, &c)| c > 0).map(
                        |(k, &c)| {
                            let x0 = lo + k as f64 * width;
                            Rectangle::new(
                                [(x0, 0.0), (x0 + width, c as f64)],
                                color.mix(0.75).filled(),
                            )
                        },
                    ))?;
                    chart.draw_series(counts[i].iter().enumerate().filter(|(_, &c)| c > 0).map(
                        |(k, &c)| {
                            let x0 = lo + k as f64 * width;
                            Rectangle::new(
                                [(x0, 0.0), (x0 + width, c as f64)],
                                color.stroke_width(1),
                            )
                        },
                    ))?;
                    if let Some(t) = self.fig.target {
                        let target = [(t, 0.0), (t, top * 1.1)];
                        clip::line(&mut chart, target, Rgb::TARGET.rgb().stroke_width(2))?;
                    }
                }
            }
            DistributionStyle::Strip => {
                let n = self.fig.groups.len();
                let labels: Vec<&str> = self.fig.groups.iter().map(|g| g.label.as_str()).collect();
                let label_w = labels
                    .iter()
                    .map(|l| text_width(l, TICK_SIZE))
                    .max()
                    .unwrap_or(0);
                // Row i sits at y = n - 1 - i, so the first group is on top.
                let fmt = move |y: &f64| {
                    let r = y.round();
                    if (y - r).abs() < 1e-6 && r >= 0.0 && (r as usize) < n {
                        labels[n - 1 - r as usize].to_string()
                    } else {
                        String::new()
                    }
                };
                let axes = Axes {
                    x: self.range,
                    y: [-0.6, n as f64 - 0.4],
                    x_desc: &self.fig.value_label,
                    y_desc: "",
                    equal_aspect: false,
                    y_fmt: Some(&fmt),
                    mesh: true,
                    y_labels: Some(n),
                    y_label_area: Some(label_w.clamp(40, 400) + 24),
                };
                let mut chart = panel_chart(&cells[0], "", &axes)?;
                for (i, g) in self.fig.groups.iter().enumerate() {
                    let row = (n - 1 - i) as f64;
                    let color = g.color.unwrap_or_else(|| palette(i)).rgb();
                    let finite: Vec<f64> =
                        g.values.iter().copied().filter(|v| v.is_finite()).collect();
                    let dots = finite
                        .iter()
                        .enumerate()
                        .map(|(j, &v)| (v, row + 0.28 * jitter(i, j)));
                    clip::circles(&mut chart, dots, 4, color.mix(0.65).filled())?;
                    if !finite.is_empty() {
                        let mean = finite.iter().sum::<f64>() / finite.len() as f64;
                        let bar = [(mean, row - 0.38), (mean, row + 0.38)];
                        clip::line(&mut chart, bar, BLACK.stroke_width(3))?;
                    }
                }
                if let Some(t) = self.fig.target {
                    let target = [(t, -0.6), (t, n as f64 - 0.4)];
                    clip::line(&mut chart, target, Rgb::TARGET.rgb().stroke_width(2))?;
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::jitter;

    #[test]
    fn jitter_is_deterministic_and_bounded() {
        let a: Vec<f64> = (0..100).map(|j| jitter(2, j)).collect();
        let b: Vec<f64> = (0..100).map(|j| jitter(2, j)).collect();
        assert_eq!(a, b);
        assert!(a.iter().all(|v| (-1.0..1.0).contains(v)));
        assert!(a.iter().any(|v| *v < -0.5) && a.iter().any(|v| *v > 0.5));
    }
}
