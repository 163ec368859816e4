//! Panels of named 2-D point sets (Fig 5.3; also the base of Figs 5.6 and 5.9).

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::clip;
use crate::error::{check_finite, check_opacity, check_panel_size, check_range};
use crate::render::{
    auto_columns, panel_chart, write_scene, Axes, Bounds, Chart, DrawResult, Layout, Legend, Scene,
    Swatch, Written,
};
use crate::style::{palette, Marker, Rgb};
use crate::PlotError;

/// A named set of 2-D points, drawn with one marker and colour.
#[derive(Debug, Clone, PartialEq)]
pub struct PointSet {
    /// Legend label, e.g. `"middle joint"`; empty for no legend entry.
    pub label: String,
    /// The points `[x, y]`; non-finite points are skipped.
    pub points: Vec<[f64; 2]>,
    /// Colour; `None` is [`palette`]`(index of the set in its panel)`.
    pub color: Option<Rgb>,
    /// Marker shape.
    pub marker: Marker,
}

impl PointSet {
    /// Circles in the palette colour.
    pub fn new(label: impl Into<String>, points: Vec<[f64; 2]>) -> Self {
        PointSet {
            label: label.into(),
            points,
            color: None,
            marker: Marker::Circle,
        }
    }

    /// Sets the colour.
    pub fn with_color(mut self, color: Rgb) -> Self {
        self.color = Some(color);
        self
    }

    /// Sets the marker.
    pub fn with_marker(mut self, marker: Marker) -> Self {
        self.marker = marker;
        self
    }
}

/// A background shape drawn below the points, in data coordinates.
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    /// An axis-aligned rectangle.
    Rect {
        /// Lower-left corner.
        min: [f64; 2],
        /// Upper-right corner.
        max: [f64; 2],
        /// Fill colour, `None` for no fill.
        fill: Option<Rgb>,
        /// Outline colour, `None` for no outline.
        stroke: Option<Rgb>,
        /// Outline width in pixels.
        width: u32,
    },
    /// A polyline through the points (two points for a segment).
    Line {
        /// Vertices.
        points: Vec<[f64; 2]>,
        /// Colour.
        color: Rgb,
        /// Width in pixels.
        width: u32,
    },
}

impl Shape {
    fn check(&self, what: &str) -> Result<(), PlotError> {
        match self {
            Shape::Rect { min, max, .. } => {
                check_finite(what, min)?;
                check_finite(what, max)
            }
            Shape::Line { points, .. } => points.iter().try_for_each(|p| check_finite(what, p)),
        }
    }

    fn extend(&self, b: &mut Bounds) {
        match self {
            Shape::Rect { min, max, .. } => {
                b.include(min[0], min[1]);
                b.include(max[0], max[1]);
            }
            Shape::Line { points, .. } => points.iter().for_each(|p| b.include(p[0], p[1])),
        }
    }
}

/// One panel of [`ScatterPanels`], usually one setting.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ScatterPanel {
    /// Panel title, e.g. `"β = 100"`.
    pub title: String,
    /// The point sets, drawn in order.
    pub sets: Vec<PointSet>,
    /// A target drawn as a red cross.
    pub target: Option<[f64; 2]>,
    /// Background shapes drawn first.
    pub shapes: Vec<Shape>,
}

impl ScatterPanel {
    /// A blank panel: an empty cell in the grid, e.g. to start the next row early.
    pub fn blank() -> Self {
        ScatterPanel::default()
    }

    /// True for a panel without title, sets, target and shapes, which leaves its cell
    /// empty.
    pub fn is_blank(&self) -> bool {
        self.title.is_empty()
            && self.sets.is_empty()
            && self.target.is_none()
            && self.shapes.is_empty()
    }
}

/// A grid of scatter panels with a shared legend (Fig 5.3).
#[derive(Debug, Clone, PartialEq)]
pub struct ScatterPanels {
    /// Figure title; `None` for none.
    pub title: Option<String>,
    /// The panels in row-major order; [`ScatterPanel::blank`] leaves a cell empty.
    pub panels: Vec<ScatterPanel>,
    /// x-axis label with unit.
    pub x_label: String,
    /// y-axis label with unit.
    pub y_label: String,
    /// One data unit spans as many pixels on both axes (the ranges are widened).
    pub equal_aspect: bool,
    /// All panels use the same ranges (fitted to all data); else each fits its own.
    pub shared_axes: bool,
    /// Fixed x range; `None` fits the data, targets and shapes.
    pub x_range: Option<[f64; 2]>,
    /// Fixed y range; `None` fits the data, targets and shapes.
    pub y_range: Option<[f64; 2]>,
    /// Panels per row; 0 chooses up to four.
    pub columns: usize,
    /// Size of one panel in pixels.
    pub panel_size: [u32; 2],
    /// Marker radius in pixels (1..=20).
    pub marker_size: u32,
    /// Marker opacity in (0, 1].
    pub opacity: f64,
}

impl ScatterPanels {
    /// Shared, equal-aspect axes in metres, 380 × 380 px panels, radius-4 markers at
    /// opacity 0.7.
    pub fn new(panels: Vec<ScatterPanel>) -> Self {
        ScatterPanels {
            title: None,
            panels,
            x_label: "x [m]".to_string(),
            y_label: "y [m]".to_string(),
            equal_aspect: true,
            shared_axes: true,
            x_range: None,
            y_range: None,
            columns: 0,
            panel_size: [380, 380],
            marker_size: 4,
            opacity: 0.7,
        }
    }

    /// Sets the figure title.
    pub fn with_title(mut self, title: impl Into<String>) -> Self {
        self.title = Some(title.into());
        self
    }
}

pub(crate) struct ScatterScene<'a> {
    pub fig: &'a ScatterPanels,
    pub layout: Layout,
    pub ranges: Vec<([f64; 2], [f64; 2])>,
}

/// Validates a scatter figure and computes per-panel ranges and the legend.
pub(crate) fn prepare<'a>(
    fig: &'a ScatterPanels,
    name: &str,
) -> Result<ScatterScene<'a>, PlotError> {
    check_panel_size(&format!("{name}: panel_size"), fig.panel_size)?;
    check_range(&format!("{name}: x_range"), fig.x_range)?;
    check_range(&format!("{name}: y_range"), fig.y_range)?;
    check_opacity(&format!("{name}: opacity"), fig.opacity)?;
    if !(1..=20).contains(&fig.marker_size) {
        return Err(PlotError::invalid(
            format!("{name}: marker_size"),
            format!("{}; use 1..=20 px", fig.marker_size),
        ));
    }
    if fig.panels.is_empty() {
        return Err(PlotError::empty(format!("{name}: panels")));
    }
    let mut legend = Legend::default();
    let mut any = false;
    let mut has_target = false;
    let mut per_panel = Vec::with_capacity(fig.panels.len());
    for (p, panel) in fig.panels.iter().enumerate() {
        let ctx = format!("{name}: panel {p} ({:?})", panel.title);
        let mut b = Bounds::empty();
        if let Some(t) = panel.target {
            check_finite(&format!("{ctx}: target"), &t)?;
            b.include(t[0], t[1]);
            has_target = true;
        }
        for (k, s) in panel.shapes.iter().enumerate() {
            s.check(&format!("{ctx}: shape {k}"))?;
            s.extend(&mut b);
        }
        for (i, set) in panel.sets.iter().enumerate() {
            let color = set.color.unwrap_or_else(|| palette(i));
            legend.add(&set.label, color, Swatch::Marker(set.marker));
            for q in &set.points {
                if q[0].is_finite() && q[1].is_finite() {
                    any = true;
                    b.include(q[0], q[1]);
                }
            }
        }
        per_panel.push(b);
    }
    if !any {
        return Err(PlotError::empty(format!(
            "{name}: no finite point in any panel"
        )));
    }
    if has_target {
        legend.add("target", Rgb::TARGET, Swatch::Cross);
    }
    let mut all = Bounds::empty();
    per_panel.iter().for_each(|b| all.union(b));
    let ranges = per_panel
        .iter()
        .map(|b| {
            let b = if fig.shared_axes || b.is_empty() {
                all
            } else {
                *b
            }
            .padded(0.06);
            (fig.x_range.unwrap_or(b.x), fig.y_range.unwrap_or(b.y))
        })
        .collect();
    let cols = auto_columns(fig.panels.len(), fig.columns);
    let layout = Layout::new(
        fig.panels.len(),
        cols,
        fig.panel_size,
        fig.title.as_deref(),
        legend.entries,
    );
    Ok(ScatterScene {
        fig,
        layout,
        ranges,
    })
}

pub(crate) fn draw_shape<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    shape: &Shape,
) -> DrawResult<DB> {
    match shape {
        Shape::Rect {
            min,
            max,
            fill,
            stroke,
            width,
        } => {
            if let Some(f) = fill {
                clip::rect(chart, (min[0], min[1]), (max[0], max[1]), f.rgb().filled())?;
            }
            if let Some(s) = stroke {
                let outline = [
                    (min[0], min[1]),
                    (max[0], min[1]),
                    (max[0], max[1]),
                    (min[0], max[1]),
                    (min[0], min[1]),
                ];
                clip::line(chart, outline, s.rgb().stroke_width(*width))?;
            }
        }
        Shape::Line {
            points,
            color,
            width,
        } => {
            let pts = points.iter().map(|p| (p[0], p[1]));
            clip::line(chart, pts, color.rgb().stroke_width(*width))?;
        }
    }
    Ok(())
}

impl Scene for ScatterScene<'_> {
    fn size(&self) -> (u32, u32) {
        self.layout.size()
    }

    fn ranges(&self) -> Vec<[f64; 2]> {
        self.ranges.iter().flat_map(|&(x, y)| [x, y]).collect()
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        let cells = self.layout.split(root)?;
        for ((cell, panel), &(x, y)) in cells.iter().zip(&self.fig.panels).zip(&self.ranges) {
            if panel.is_blank() {
                continue;
            }
            let axes = Axes {
                x,
                y,
                x_desc: &self.fig.x_label,
                y_desc: &self.fig.y_label,
                equal_aspect: self.fig.equal_aspect,
                y_fmt: None,
                mesh: true,
                y_labels: None,
                y_label_area: None,
            };
            let mut chart = panel_chart(cell, &panel.title, &axes)?;
            for s in &panel.shapes {
                draw_shape(&mut chart, s)?;
            }
            for (i, set) in panel.sets.iter().enumerate() {
                let pts: Vec<(f64, f64)> = set.points.iter().map(|p| (p[0], p[1])).collect();
                clip::draw_points(
                    &mut chart,
                    &pts,
                    set.marker,
                    self.fig.marker_size as i32,
                    set.color.unwrap_or_else(|| palette(i)),
                    self.fig.opacity,
                )?;
            }
            if let Some(t) = panel.target {
                clip::draw_target(&mut chart, (t[0], t[1]))?;
            }
        }
        Ok(())
    }
}

/// Draws a grid of scatter panels, each with its point sets, optional background
/// shapes and an optional red target cross; one legend below for all set labels.
///
/// Writes `stem.png` and `stem.svg`. See the [crate docs](crate) for the errors.
///
/// ```
/// use empowered_plot::{scatter_panels, PointSet, ScatterPanel, ScatterPanels};
/// let dir = tempfile::tempdir()?;
/// let panel = ScatterPanel {
///     title: "REPS".into(),
///     sets: vec![
///         PointSet::new("middle joint", vec![[0.5, 1.2], [0.52, 1.21]]),
///         PointSet::new("end effector", vec![[1.5, 0.1], [1.49, 0.12]]),
///     ],
///     target: Some([1.5, 0.1]),
///     shapes: vec![],
/// };
/// scatter_panels(&ScatterPanels::new(vec![panel]), dir.path().join("fig5_3"))?;
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn scatter_panels(fig: &ScatterPanels, stem: impl AsRef<Path>) -> Result<Written, PlotError> {
    let scene = prepare(fig, "scatter_panels")?;
    write_scene(&scene, stem.as_ref())
}
