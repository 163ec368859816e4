//! The table tennis table and landing points on it (Figs 5.6 and 5.9).

use std::path::Path;

use crate::error::check_finite;
use crate::render::{write_scene, Bounds, Written};
use crate::scatter::{prepare, PointSet, ScatterPanel, ScatterPanels, Shape};
use crate::style::{palette, Rgb};
use crate::PlotError;

/// Table tennis table geometry. Coordinates: x across the table, y along it (towards
/// the opponent), z up; the net is at `y = centre[1]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TableGeometry {
    /// Length along y in metres (2.74).
    pub length: f64,
    /// Width along x in metres (1.525).
    pub width: f64,
    /// Centre of the playing surface `[x, y, z]` (origin).
    pub centre: [f64; 3],
    /// Net height above the surface in metres (0.1525).
    pub net_height: f64,
    /// How far the net reaches beyond each side line in metres (0.1525).
    pub net_overhang: f64,
}

impl Default for TableGeometry {
    fn default() -> Self {
        TableGeometry {
            length: 2.74,
            width: 1.525,
            centre: [0.0, 0.0, 0.0],
            net_height: 0.1525,
            net_overhang: 0.1525,
        }
    }
}

pub(crate) const TABLE_FILL: Rgb = Rgb(214, 228, 242);
pub(crate) const TABLE_EDGE: Rgb = Rgb(60, 70, 90);
pub(crate) const NET: Rgb = Rgb(30, 30, 30);

impl TableGeometry {
    pub(crate) fn check(&self, what: &str) -> Result<(), PlotError> {
        check_finite(
            what,
            &[self.length, self.width, self.net_height, self.net_overhang],
        )?;
        check_finite(what, &self.centre)?;
        if self.length <= 0.0
            || self.width <= 0.0
            || self.net_height < 0.0
            || self.net_overhang < 0.0
        {
            return Err(PlotError::invalid(
                what,
                "length and width must be > 0, net height and overhang >= 0",
            ));
        }
        Ok(())
    }

    /// Half extents `(x, y)`.
    pub(crate) fn half(&self) -> (f64, f64) {
        (0.5 * self.width, 0.5 * self.length)
    }

    /// The top view (x, y) as background shapes: surface, centre line, net.
    pub(crate) fn top_shapes(&self) -> Vec<Shape> {
        let [cx, cy, _] = self.centre;
        let (hx, hy) = self.half();
        let net_x = hx + self.net_overhang;
        vec![
            Shape::Rect {
                min: [cx - hx, cy - hy],
                max: [cx + hx, cy + hy],
                fill: Some(TABLE_FILL),
                stroke: Some(TABLE_EDGE),
                width: 2,
            },
            Shape::Line {
                points: vec![[cx, cy - hy], [cx, cy + hy]],
                color: Rgb(150, 160, 175),
                width: 1,
            },
            Shape::Line {
                points: vec![[cx - net_x, cy], [cx + net_x, cy]],
                color: NET,
                width: 3,
            },
        ]
    }
}

/// Which part of the table a top view shows at least.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TableRegion {
    /// The opponent's half, `y ∈ [centre, centre + length / 2]`, and a little of the net side.
    #[default]
    OpponentHalf,
    /// The whole table.
    Full,
}

/// One setting's landing points in [`TableTopView`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LandingPanel {
    /// Panel title, e.g. `"β = 10"`.
    pub title: String,
    /// Landing points `[x, y]` in the table plane; non-finite points are skipped.
    pub points: Vec<[f64; 2]>,
    /// Target, drawn as a red cross.
    pub target: Option<[f64; 2]>,
    /// Point colour; `None` is [`palette`]`(panel index)`.
    pub color: Option<Rgb>,
}

impl LandingPanel {
    /// A blank panel: an empty cell in the grid, e.g. to start the next row early.
    pub fn blank() -> Self {
        LandingPanel::default()
    }

    /// True for a panel without title, points and target, which leaves its cell empty.
    pub fn is_blank(&self) -> bool {
        self.title.is_empty() && self.points.is_empty() && self.target.is_none()
    }
}

/// A top view of the table per setting with the ball's landing points (Figs 5.6, 5.9).
#[derive(Debug, Clone, PartialEq)]
pub struct TableTopView {
    /// Figure title; `None` for none.
    pub title: Option<String>,
    /// One panel per setting; [`LandingPanel::blank`] leaves a cell empty.
    pub panels: Vec<LandingPanel>,
    /// The table.
    pub table: TableGeometry,
    /// The region always shown; the view grows to include every finite point.
    pub region: TableRegion,
    /// Panels per row; 0 chooses up to four.
    pub columns: usize,
    /// Size of one panel in pixels.
    pub panel_size: [u32; 2],
}

impl TableTopView {
    /// The standard table, opponent half, 360 × 380 px panels.
    pub fn new(panels: Vec<LandingPanel>) -> Self {
        TableTopView {
            title: None,
            panels,
            table: TableGeometry::default(),
            region: TableRegion::OpponentHalf,
            columns: 0,
            panel_size: [360, 380],
        }
    }

    /// Sets the figure title.
    pub fn with_title(mut self, title: impl Into<String>) -> Self {
        self.title = Some(title.into());
        self
    }
}

/// Draws a top view of the table per setting with its landing points and target:
/// x across the table horizontally, y along it vertically, the net at the bottom of
/// the opponent half. A convenience over [`scatter_panels`](crate::scatter_panels)
/// with equal aspect and shared axes.
///
/// Writes `stem.png` and `stem.svg`. See the [crate docs](crate) for the errors.
///
/// ```
/// use empowered_plot::{table_top_view, LandingPanel, TableTopView};
/// let dir = tempfile::tempdir()?;
/// let panel = LandingPanel {
///     title: "REPS".into(),
///     points: vec![[0.3, 1.0], [0.31, 1.02]],
///     target: Some([0.3, 1.0]),
///     color: None,
/// };
/// table_top_view(&TableTopView::new(vec![panel]), dir.path().join("fig5_6"))?;
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn table_top_view(fig: &TableTopView, stem: impl AsRef<Path>) -> Result<Written, PlotError> {
    fig.table.check("table_top_view: table")?;
    let t = &fig.table;
    let [cx, cy, _] = t.centre;
    let (hx, hy) = t.half();
    let mut b = Bounds::empty();
    let margin = 0.12;
    b.include(cx - hx - t.net_overhang - margin, cy + hy + margin);
    b.include(
        cx + hx + t.net_overhang + margin,
        match fig.region {
            TableRegion::OpponentHalf => cy - 0.2,
            TableRegion::Full => cy - hy - margin,
        },
    );
    for p in &fig.panels {
        for q in &p.points {
            b.include(q[0], q[1]);
        }
        if let Some(q) = p.target {
            b.include(q[0], q[1]);
        }
    }
    let b = b.padded(0.03);
    let shapes = t.top_shapes();
    let panels = fig
        .panels
        .iter()
        .enumerate()
        .map(|(i, p)| {
            if p.is_blank() {
                return ScatterPanel::blank();
            }
            ScatterPanel {
                title: p.title.clone(),
                sets: vec![PointSet::new("", p.points.clone())
                    .with_color(p.color.unwrap_or_else(|| palette(i)))],
                target: p.target,
                shapes: shapes.clone(),
            }
        })
        .collect();
    let scatter = ScatterPanels {
        title: fig.title.clone(),
        panels,
        x_label: "x (across) [m]".to_string(),
        y_label: "y (along) [m]".to_string(),
        equal_aspect: true,
        shared_axes: true,
        x_range: Some(b.x),
        y_range: Some(b.y),
        columns: fig.columns,
        panel_size: fig.panel_size,
        marker_size: 4,
        opacity: 0.75,
    };
    let scene = prepare(&scatter, "table_top_view")?;
    write_scene(&scene, stem.as_ref())
}
