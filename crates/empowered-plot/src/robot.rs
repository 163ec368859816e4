//! A robot stick figure with racket, ball and table in 2-D projections (Fig 5.4).

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::clip;
use crate::error::{check_finite, check_panel_size};
use crate::render::{
    panel_chart, write_scene, Axes, Bounds, DrawResult, Layout, Legend, Scene, Swatch, Written,
};
use crate::style::{palette, Marker, Rgb};
use crate::table::{TableGeometry, NET, TABLE_EDGE, TABLE_FILL};
use crate::PlotError;

/// A flat disc in 3-D, e.g. the racket face.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Disc {
    /// Centre `[x, y, z]`.
    pub centre: [f64; 3],
    /// Normal of the face (need not be unit length, must be non-zero).
    pub normal: [f64; 3],
    /// Radius in metres (> 0).
    pub radius: f64,
}

/// One posture of the robot in [`RobotScene`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RobotFrame {
    /// Legend label, e.g. `"t = 0.40 s"`.
    pub label: String,
    /// The kinematic chain: joint positions `[x, y, z]` from the base to the flange,
    /// drawn as a polyline with a dot per joint.
    pub joints: Vec<[f64; 3]>,
    /// The racket, drawn as a filled ellipse (its projection).
    pub racket: Option<Disc>,
    /// The ball at this frame.
    pub ball: Option<[f64; 3]>,
    /// Colour; `None` is [`palette`]`(frame index)`.
    pub color: Option<Rgb>,
}

/// An orthographic view of the scene.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Projection {
    /// Looking along −x: y horizontal, z up.
    Side,
    /// Looking down −z: x horizontal, y up (as in [`table_top_view`](crate::table_top_view)).
    Top,
    /// Looking along +y (from the robot's side towards the opponent): x horizontal, z up.
    Front,
    /// A camera on a sphere around the scene: `azimuth_deg` around z measured from +x,
    /// `elevation_deg` above the table plane; z stays up on screen.
    Oblique {
        /// Azimuth in degrees.
        azimuth_deg: f64,
        /// Elevation in degrees, in [−90, 90].
        elevation_deg: f64,
    },
}

impl Projection {
    fn basis(self) -> ([f64; 3], [f64; 3]) {
        match self {
            Projection::Side => ([0.0, 1.0, 0.0], [0.0, 0.0, 1.0]),
            Projection::Top => ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
            Projection::Front => ([1.0, 0.0, 0.0], [0.0, 0.0, 1.0]),
            Projection::Oblique {
                azimuth_deg,
                elevation_deg,
            } => {
                let (a, e) = (azimuth_deg.to_radians(), elevation_deg.to_radians());
                let right = [-a.sin(), a.cos(), 0.0];
                let up = [-e.sin() * a.cos(), -e.sin() * a.sin(), e.cos()];
                (right, up)
            }
        }
    }

    fn labels(self) -> (String, &'static str, &'static str) {
        match self {
            Projection::Side => ("side view".into(), "y [m]", "z [m]"),
            Projection::Top => ("top view".into(), "x [m]", "y [m]"),
            Projection::Front => ("front view".into(), "x [m]", "z [m]"),
            Projection::Oblique {
                azimuth_deg,
                elevation_deg,
            } => (
                format!("view from azimuth {azimuth_deg:.0}°, elevation {elevation_deg:.0}°"),
                "",
                "",
            ),
        }
    }

    fn project(self, p: [f64; 3]) -> (f64, f64) {
        let (r, u) = self.basis();
        (dot(r, p), dot(u, p))
    }
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn unit(a: [f64; 3]) -> [f64; 3] {
    let n = dot(a, a).sqrt();
    [a[0] / n, a[1] / n, a[2] / n]
}

impl Disc {
    /// Points on the rim.
    fn rim(&self, n: usize) -> Vec<[f64; 3]> {
        let nrm = unit(self.normal);
        let aux = if nrm[0].abs() < 0.9 {
            [1.0, 0.0, 0.0]
        } else {
            [0.0, 1.0, 0.0]
        };
        let u = unit(cross(nrm, aux));
        let v = cross(nrm, u);
        (0..n)
            .map(|k| {
                let t = k as f64 / n as f64 * std::f64::consts::TAU;
                let (c, s) = (t.cos() * self.radius, t.sin() * self.radius);
                [
                    self.centre[0] + c * u[0] + s * v[0],
                    self.centre[1] + c * u[1] + s * v[1],
                    self.centre[2] + c * u[2] + s * v[2],
                ]
            })
            .collect()
    }
}

/// The robot scene of Fig 5.4: postures overlaid in each of several projections.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotScene {
    /// Figure title; `None` for none.
    pub title: Option<String>,
    /// Postures, overlaid in every view (e.g. a strike at a few instants).
    pub frames: Vec<RobotFrame>,
    /// The ball's path, drawn as a thin grey line.
    pub ball_path: Vec<[f64; 3]>,
    /// The table, if drawn.
    pub table: Option<TableGeometry>,
    /// The views, side by side.
    pub projections: Vec<Projection>,
    /// Size of one view in pixels.
    pub panel_size: [u32; 2],
}

impl RobotScene {
    /// Side, top and an oblique view (azimuth −60°, elevation 25°), 440 × 400 px each,
    /// with the standard table.
    pub fn new(frames: Vec<RobotFrame>, ball_path: Vec<[f64; 3]>) -> Self {
        RobotScene {
            title: None,
            frames,
            ball_path,
            table: Some(TableGeometry::default()),
            projections: vec![
                Projection::Side,
                Projection::Top,
                Projection::Oblique {
                    azimuth_deg: -60.0,
                    elevation_deg: 25.0,
                },
            ],
            panel_size: [440, 400],
        }
    }

    /// Sets the figure title.
    pub fn with_title(mut self, title: impl Into<String>) -> Self {
        self.title = Some(title.into());
        self
    }
}

struct RobotDraw<'a> {
    scene: &'a RobotScene,
    layout: Layout,
    bounds: Vec<Bounds>,
}

/// The table surface and net as 3-D polygons.
fn table_polys(t: &TableGeometry) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
    let [cx, cy, cz] = t.centre;
    let (hx, hy) = t.half();
    let surface = vec![
        [cx - hx, cy - hy, cz],
        [cx + hx, cy - hy, cz],
        [cx + hx, cy + hy, cz],
        [cx - hx, cy + hy, cz],
    ];
    let nx = hx + t.net_overhang;
    let net = vec![
        [cx - nx, cy, cz],
        [cx + nx, cy, cz],
        [cx + nx, cy, cz + t.net_height],
        [cx - nx, cy, cz + t.net_height],
    ];
    (surface, net)
}

fn finite3(p: &[f64; 3]) -> bool {
    p.iter().all(|v| v.is_finite())
}

/// Draws the robot postures, racket discs, ball and table in each projection.
///
/// Writes `stem.png` and `stem.svg`. See the [crate docs](crate) for the errors.
///
/// ```
/// use empowered_plot::{robot_rendering, Disc, RobotFrame, RobotScene};
/// let dir = tempfile::tempdir()?;
/// let frame = RobotFrame {
///     label: "t = 0".into(),
///     joints: vec![[0.0, -1.6, 1.5], [0.0, -1.6, 1.2], [0.3, -1.4, 1.0], [0.5, -1.2, 0.9]],
///     racket: Some(Disc { centre: [0.6, -1.1, 0.9], normal: [0.0, 1.0, 0.2], radius: 0.08 }),
///     ball: Some([0.6, -1.0, 0.9]),
///     color: None,
/// };
/// robot_rendering(&RobotScene::new(vec![frame], vec![]), dir.path().join("fig5_4"))?;
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn robot_rendering(scene: &RobotScene, stem: impl AsRef<Path>) -> Result<Written, PlotError> {
    check_panel_size("robot_rendering: panel_size", scene.panel_size)?;
    if scene.projections.is_empty() {
        return Err(PlotError::empty("robot_rendering: projections"));
    }
    for p in &scene.projections {
        if let Projection::Oblique {
            azimuth_deg,
            elevation_deg,
        } = *p
        {
            check_finite(
                "robot_rendering: oblique projection",
                &[azimuth_deg, elevation_deg],
            )?;
            if elevation_deg.abs() > 90.0 {
                return Err(PlotError::invalid(
                    "robot_rendering: elevation_deg",
                    format!("{elevation_deg}; use a value in [-90, 90]"),
                ));
            }
        }
    }
    if let Some(t) = &scene.table {
        t.check("robot_rendering: table")?;
    }
    let mut pts: Vec<[f64; 3]> = Vec::new();
    let mut legend = Legend::default();
    for (i, f) in scene.frames.iter().enumerate() {
        let ctx = format!("robot_rendering: frame {i} ({:?})", f.label);
        if let Some(d) = &f.racket {
            check_finite(&format!("{ctx}: racket"), &d.centre)?;
            check_finite(&format!("{ctx}: racket"), &d.normal)?;
            check_finite(&format!("{ctx}: racket"), &[d.radius])?;
            if d.radius <= 0.0 || dot(d.normal, d.normal) < 1e-24 {
                return Err(PlotError::invalid(
                    format!("{ctx}: racket"),
                    "the radius must be > 0 and the normal non-zero",
                ));
            }
            pts.extend(d.rim(16));
        }
        pts.extend(f.joints.iter().filter(|p| finite3(p)));
        pts.extend(f.ball.iter().filter(|p| finite3(p)));
        legend.add(
            &f.label,
            f.color.unwrap_or_else(|| palette(i)),
            Swatch::Line,
        );
    }
    pts.extend(scene.ball_path.iter().filter(|p| finite3(p)));
    if pts.is_empty() {
        return Err(PlotError::empty(
            "robot_rendering: no finite joint, racket or ball position",
        ));
    }
    if scene.ball_path.iter().any(finite3) {
        legend.add("ball path", Rgb::GREY, Swatch::Line);
    }
    if scene.frames.iter().any(|f| f.ball.is_some()) {
        legend.add("ball", Rgb(250, 200, 40), Swatch::Marker(Marker::Circle));
    }
    if let Some(t) = &scene.table {
        let (s, n) = table_polys(t);
        pts.extend(s);
        pts.extend(n);
    }
    let bounds = scene
        .projections
        .iter()
        .map(|p| {
            let mut b = Bounds::empty();
            for q in &pts {
                let (x, y) = p.project(*q);
                b.include(x, y);
            }
            b.padded(0.05)
        })
        .collect();
    let layout = Layout::new(
        scene.projections.len(),
        scene.projections.len(),
        scene.panel_size,
        scene.title.as_deref(),
        legend.entries,
    );
    write_scene(
        &RobotDraw {
            scene,
            layout,
            bounds,
        },
        stem.as_ref(),
    )
}

impl Scene for RobotDraw<'_> {
    fn size(&self) -> (u32, u32) {
        self.layout.size()
    }

    fn ranges(&self) -> Vec<[f64; 2]> {
        self.bounds.iter().flat_map(|b| [b.x, b.y]).collect()
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        let cells = self.layout.split(root)?;
        for ((cell, &proj), b) in cells.iter().zip(&self.scene.projections).zip(&self.bounds) {
            let (title, xd, yd) = proj.labels();
            let oblique = matches!(proj, Projection::Oblique { .. });
            let axes = Axes {
                x: b.x,
                y: b.y,
                x_desc: xd,
                y_desc: yd,
                equal_aspect: true,
                y_fmt: None,
                mesh: !oblique,
                y_labels: None,
                y_label_area: None,
            };
            let mut chart = panel_chart(cell, &title, &axes)?;
            let pr = |p: &[f64; 3]| proj.project(*p);
            if let Some(t) = &self.scene.table {
                let (surface, net) = table_polys(t);
                for (poly, fill, alpha) in [(surface, TABLE_FILL, 1.0), (net, NET, 0.35)] {
                    let mut poly: Vec<_> = poly.iter().map(pr).collect();
                    clip::polygon(&mut chart, &poly, fill.rgb().mix(alpha).filled())?;
                    poly.push(poly[0]);
                    clip::line(&mut chart, poly, TABLE_EDGE.rgb().stroke_width(1))?;
                }
            }
            let nan = (f64::NAN, f64::NAN);
            let path = self
                .scene
                .ball_path
                .iter()
                .map(|p| if finite3(p) { pr(p) } else { nan });
            clip::line(&mut chart, path, Rgb::GREY.rgb().stroke_width(1))?;
            for (i, f) in self.scene.frames.iter().enumerate() {
                let c = f.color.unwrap_or_else(|| palette(i)).rgb();
                let chain: Vec<_> = f
                    .joints
                    .iter()
                    .map(|p| if finite3(p) { pr(p) } else { nan })
                    .collect();
                clip::line(&mut chart, chain.iter().copied(), c.stroke_width(4))?;
                clip::circles(&mut chart, chain, 4, BLACK.filled())?;
                if let Some(d) = &f.racket {
                    let mut rim: Vec<_> = d.rim(48).iter().map(pr).collect();
                    clip::polygon(&mut chart, &rim, c.mix(0.45).filled())?;
                    rim.push(rim[0]);
                    clip::line(&mut chart, rim, c.stroke_width(2))?;
                }
                if let Some(ball) = f.ball.filter(finite3) {
                    let p = [pr(&ball)];
                    clip::circles(&mut chart, p, 5, RGBColor(250, 200, 40).filled())?;
                    clip::circles(&mut chart, p, 5, BLACK.stroke_width(1))?;
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn views_are_not_mirrored() {
        // right × up must point towards the camera for every projection.
        for p in [
            Projection::Side,
            Projection::Top,
            Projection::Front,
            Projection::Oblique {
                azimuth_deg: -60.0,
                elevation_deg: 25.0,
            },
        ] {
            let (r, u) = p.basis();
            assert!((dot(r, r) - 1.0).abs() < 1e-12 && dot(r, u).abs() < 1e-12);
            let towards_camera = cross(r, u);
            assert!(
                (dot(towards_camera, towards_camera) - 1.0).abs() < 1e-12,
                "{p:?}"
            );
        }
        assert_eq!(Projection::Top.project([1.0, 2.0, 3.0]), (1.0, 2.0));
        assert_eq!(Projection::Side.project([1.0, 2.0, 3.0]), (2.0, 3.0));
    }

    #[test]
    fn the_disc_rim_lies_on_the_disc() {
        let d = Disc {
            centre: [1.0, 2.0, 3.0],
            normal: [0.0, 2.0, 1.0],
            radius: 0.5,
        };
        let n = unit(d.normal);
        for p in d.rim(12) {
            let v = [p[0] - 1.0, p[1] - 2.0, p[2] - 3.0];
            assert!((dot(v, v).sqrt() - 0.5).abs() < 1e-12);
            assert!(dot(v, n).abs() < 1e-12);
        }
    }
}
