//! 3-D ball paths in side and top view (Fig 5.7).

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::clip;
use crate::error::{check_finite, check_opacity, check_panel_size};
use crate::render::{
    panel_chart, write_scene, Axes, Bounds, DrawResult, Layout, Legend, Scene, Swatch, Written,
};
use crate::scatter::{draw_shape, Shape};
use crate::style::{palette, Rgb};
use crate::table::{TableGeometry, NET, TABLE_EDGE, TABLE_FILL};
use crate::PlotError;

/// The colour of incoming balls.
const INCOMING: Rgb = Rgb(150, 150, 150);

/// One setting of [`BallTrajectories`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TrajectoryPanel {
    /// Title, e.g. `"β = 100"`.
    pub title: String,
    /// Ball paths, each a sequence of positions `[x, y, z]` (x across the table, y
    /// along it, z up), drawn in the panel's colour: the returned balls, or whole paths.
    /// Non-finite points break the path.
    pub paths: Vec<Vec<[f64; 3]>>,
    /// Incoming ball paths (from the gun to the racket), drawn in grey beneath
    /// [`paths`](Self::paths) so that incoming and returned balls can be told apart.
    pub incoming: Vec<Vec<[f64; 3]>>,
    /// Target `[x, y]` on the table plane, drawn as a red cross.
    pub target: Option<[f64; 2]>,
    /// Colour; `None` is [`palette`]`(panel index)`.
    pub color: Option<Rgb>,
}

/// Ball paths per setting in two projections (Fig 5.7): each setting is a column with
/// the side view (y horizontal, z up; heights stretched to fill the panel) on top and
/// the top view (y horizontal, x vertical; equal aspect) below, both over the same y
/// range, with the table. With y to the right and x up, the top view is the table as
/// seen from below; the side view is the one from +x.
#[derive(Debug, Clone, PartialEq)]
pub struct BallTrajectories {
    /// Figure title; `None` for none.
    pub title: Option<String>,
    /// One column per setting.
    pub panels: Vec<TrajectoryPanel>,
    /// The table.
    pub table: TableGeometry,
    /// Size of one view in pixels.
    pub panel_size: [u32; 2],
    /// Opacity of each path in (0, 1].
    pub opacity: f64,
}

impl BallTrajectories {
    /// The standard table, 440 × 280 px views, opacity 0.35.
    pub fn new(panels: Vec<TrajectoryPanel>) -> Self {
        BallTrajectories {
            title: None,
            panels,
            table: TableGeometry::default(),
            panel_size: [440, 280],
            opacity: 0.35,
        }
    }

    /// Sets the figure title.
    pub fn with_title(mut self, title: impl Into<String>) -> Self {
        self.title = Some(title.into());
        self
    }
}

struct TrajScene<'a> {
    fig: &'a BallTrajectories,
    layout: Layout,
    side: Bounds,
    top: Bounds,
}

/// Draws ball paths per setting in side and top view with the table outline.
///
/// Writes `stem.png` and `stem.svg`. See the [crate docs](crate) for the errors.
///
/// ```
/// use empowered_plot::{ball_trajectories, BallTrajectories, TrajectoryPanel};
/// let dir = tempfile::tempdir()?;
/// let path: Vec<[f64; 3]> = (0..40)
///     .map(|k| { let t = k as f64 * 0.02; [0.1 * t, -1.5 + 4.0 * t, 0.3 + 2.0 * t - 4.9 * t * t] })
///     .collect();
/// let panel = TrajectoryPanel { title: "REPS".into(), paths: vec![path], incoming: vec![], target: None, color: None };
/// ball_trajectories(&BallTrajectories::new(vec![panel]), dir.path().join("fig5_7"))?;
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn ball_trajectories(
    fig: &BallTrajectories,
    stem: impl AsRef<Path>,
) -> Result<Written, PlotError> {
    check_panel_size("ball_trajectories: panel_size", fig.panel_size)?;
    check_opacity("ball_trajectories: opacity", fig.opacity)?;
    fig.table.check("ball_trajectories: table")?;
    if fig.panels.is_empty() {
        return Err(PlotError::empty("ball_trajectories: panels"));
    }
    let t = &fig.table;
    let [cx, cy, cz] = t.centre;
    let (hx, hy) = t.half();
    let mut side = Bounds::empty();
    let mut top = Bounds::empty();
    side.include(cy - hy, cz - 0.05);
    side.include(cy + hy, cz + t.net_height);
    top.include(cy - hy, cx - hx - t.net_overhang);
    top.include(cy + hy, cx + hx + t.net_overhang);
    let mut any = false;
    let mut legend = Legend::default();
    for (i, p) in fig.panels.iter().enumerate() {
        if let Some(q) = p.target {
            check_finite(
                &format!("ball_trajectories: panel {i} ({:?}): target", p.title),
                &q,
            )?;
            top.include(q[1], q[0]);
        }
        for q in p.paths.iter().chain(&p.incoming).flatten() {
            if q.iter().all(|v| v.is_finite()) {
                any = true;
                side.include(q[1], q[2]);
                top.include(q[1], q[0]);
            }
        }
    }
    if !any {
        return Err(PlotError::empty(
            "ball_trajectories: no finite ball position in any panel",
        ));
    }
    if fig.panels.iter().any(|p| !p.incoming.is_empty()) {
        legend.add("incoming ball", INCOMING, Swatch::Line);
        legend.add("returned ball (panel colour)", palette(0), Swatch::Line);
    }
    if fig.panels.iter().any(|p| p.target.is_some()) {
        legend.add("target", Rgb::TARGET, Swatch::Cross);
    }
    let mut side = side.padded(0.05);
    let mut top = top.padded(0.05);
    let y = [side.x[0].min(top.x[0]), side.x[1].max(top.x[1])];
    side.x = y;
    top.x = y;
    let n = fig.panels.len();
    let layout = Layout::new(
        2 * n,
        n,
        fig.panel_size,
        fig.title.as_deref(),
        legend.entries,
    );
    write_scene(
        &TrajScene {
            fig,
            layout,
            side,
            top,
        },
        stem.as_ref(),
    )
}

impl Scene for TrajScene<'_> {
    fn size(&self) -> (u32, u32) {
        self.layout.size()
    }

    fn ranges(&self) -> Vec<[f64; 2]> {
        vec![self.side.x, self.side.y, self.top.x, self.top.y]
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        let cells = self.layout.split(root)?;
        let n = self.fig.panels.len();
        let t = &self.fig.table;
        let [_, cy, cz] = t.centre;
        let (_, hy) = t.half();
        let side_shapes = [
            Shape::Rect {
                min: [cy - hy, cz - 0.03],
                max: [cy + hy, cz],
                fill: Some(TABLE_FILL),
                stroke: Some(TABLE_EDGE),
                width: 1,
            },
            Shape::Line {
                points: vec![[cy, cz], [cy, cz + t.net_height]],
                color: NET,
                width: 3,
            },
        ];
        // The top view with y horizontal and x vertical.
        let top_shapes: Vec<Shape> = t
            .top_shapes()
            .into_iter()
            .map(|s| match s {
                Shape::Rect {
                    min,
                    max,
                    fill,
                    stroke,
                    width,
                } => Shape::Rect {
                    min: [min[1], min[0]],
                    max: [max[1], max[0]],
                    fill,
                    stroke,
                    width,
                },
                Shape::Line {
                    points,
                    color,
                    width,
                } => Shape::Line {
                    points: points.iter().map(|p| [p[1], p[0]]).collect(),
                    color,
                    width,
                },
            })
            .collect();
        for (i, panel) in self.fig.panels.iter().enumerate() {
            let color = panel.color.unwrap_or_else(|| palette(i)).rgb();
            let style = color.mix(self.fig.opacity).stroke_width(2);
            for (row, (bounds, shapes, y_desc)) in [
                (&self.side, &side_shapes[..], "z (up) [m]"),
                (&self.top, &top_shapes[..], "x (across) [m]"),
            ]
            .into_iter()
            .enumerate()
            {
                let title = if row == 0 {
                    format!("{} — side view", panel.title)
                } else {
                    format!("{} — top view", panel.title)
                };
                let axes = Axes {
                    x: bounds.x,
                    y: bounds.y,
                    x_desc: "y (along table) [m]",
                    y_desc,
                    equal_aspect: row == 1,
                    y_fmt: None,
                    mesh: true,
                    y_labels: None,
                    y_label_area: None,
                };
                let mut chart = panel_chart(&cells[row * n + i], &title, &axes)?;
                for s in shapes {
                    draw_shape(&mut chart, s)?;
                }
                let grey = INCOMING.rgb().mix(self.fig.opacity).stroke_width(2);
                let paths = panel
                    .incoming
                    .iter()
                    .map(|p| (p, grey))
                    .chain(panel.paths.iter().map(|p| (p, style)));
                for (path, style) in paths {
                    let proj = path.iter().map(|q| {
                        if q.iter().all(|v| v.is_finite()) {
                            if row == 0 {
                                (q[1], q[2])
                            } else {
                                (q[1], q[0])
                            }
                        } else {
                            (f64::NAN, f64::NAN)
                        }
                    });
                    clip::line(&mut chart, proj, style)?;
                }
                if let Some(q) = panel.target {
                    let at = if row == 0 { (q[1], cz) } else { (q[1], q[0]) };
                    clip::draw_target(&mut chart, at)?;
                }
            }
        }
        Ok(())
    }
}
