//! Overlaid planar arm postures per setting (Fig 5.2).

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::clip;
use crate::error::{check_finite, check_opacity, check_panel_size};
use crate::render::{
    auto_columns, panel_chart, write_scene, Axes, Bounds, DrawResult, Layout, Legend, Scene,
    Swatch, Written,
};
use crate::style::{palette, Rgb};
use crate::PlotError;

/// One setting of [`ArmPostures`]: many postures of a planar arm.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ArmPanel {
    /// Panel title, e.g. `"β = 1000"`.
    pub title: String,
    /// Postures, each the joint positions `[x, y]` from base to tip (e.g. six points
    /// for five links). Non-finite points break the polyline.
    pub arms: Vec<Vec<[f64; 2]>>,
    /// Target, drawn as a red cross.
    pub target: Option<[f64; 2]>,
    /// Colour; `None` is [`palette`]`(panel index)`.
    pub color: Option<Rgb>,
}

/// A grid of panels of semi-transparent overlaid arm postures, equal aspect and
/// shared axes (Fig 5.2).
#[derive(Debug, Clone, PartialEq)]
pub struct ArmPostures {
    /// Figure title; `None` for none.
    pub title: Option<String>,
    /// One panel per setting, row-major; [`ArmPanel::blank`] leaves a cell empty.
    pub panels: Vec<ArmPanel>,
    /// Panels per row; 0 chooses up to four.
    pub columns: usize,
    /// Size of one panel in pixels.
    pub panel_size: [u32; 2],
    /// x-axis label with unit.
    pub x_label: String,
    /// y-axis label with unit.
    pub y_label: String,
    /// Opacity of each posture in (0, 1]; overlapping postures look darker.
    pub opacity: f64,
    /// Draw a dot at every joint.
    pub show_joints: bool,
}

impl ArmPanel {
    /// A blank panel: an empty cell in the grid, e.g. to start the next row early.
    pub fn blank() -> Self {
        ArmPanel::default()
    }

    /// True for a panel without title, postures and target, which leaves its cell empty.
    pub fn is_blank(&self) -> bool {
        self.title.is_empty() && self.arms.is_empty() && self.target.is_none()
    }
}

impl ArmPostures {
    /// 360 × 360 px panels, opacity 0.25, joints shown, axes in metres.
    pub fn new(panels: Vec<ArmPanel>) -> Self {
        ArmPostures {
            title: None,
            panels,
            columns: 0,
            panel_size: [360, 360],
            x_label: "x [m]".to_string(),
            y_label: "y [m]".to_string(),
            opacity: 0.25,
            show_joints: true,
        }
    }

    /// Sets the figure title.
    pub fn with_title(mut self, title: impl Into<String>) -> Self {
        self.title = Some(title.into());
        self
    }
}

struct ArmScene<'a> {
    fig: &'a ArmPostures,
    layout: Layout,
    x: [f64; 2],
    y: [f64; 2],
}

/// Draws overlaid arm postures per setting, each panel with its target cross.
///
/// Writes `stem.png` and `stem.svg`. See the [crate docs](crate) for the errors.
///
/// ```
/// use empowered_plot::{arm_postures, ArmPanel, ArmPostures};
/// let dir = tempfile::tempdir()?;
/// let arm = vec![[0.0, 0.0], [0.0, 1.0], [0.5, 1.8], [1.3, 2.0], [2.0, 1.5], [2.3, 0.8]];
/// let panel = ArmPanel { title: "REPS".into(), arms: vec![arm], target: Some([2.3, 0.8]), color: None };
/// arm_postures(&ArmPostures::new(vec![panel]), dir.path().join("fig5_2"))?;
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn arm_postures(fig: &ArmPostures, stem: impl AsRef<Path>) -> Result<Written, PlotError> {
    check_panel_size("arm_postures: panel_size", fig.panel_size)?;
    check_opacity("arm_postures: opacity", fig.opacity)?;
    if fig.panels.is_empty() {
        return Err(PlotError::empty("arm_postures: panels"));
    }
    let mut b = Bounds::empty();
    let mut legend = Legend::default();
    let mut any = false;
    for (i, p) in fig.panels.iter().enumerate() {
        if let Some(t) = p.target {
            check_finite(
                &format!("arm_postures: panel {i} ({:?}): target", p.title),
                &t,
            )?;
            b.include(t[0], t[1]);
        }
        for q in p.arms.iter().flatten() {
            if q[0].is_finite() && q[1].is_finite() {
                any = true;
                b.include(q[0], q[1]);
            }
        }
    }
    if !any {
        return Err(PlotError::empty(
            "arm_postures: no finite joint position in any panel",
        ));
    }
    if fig.panels.iter().any(|p| p.target.is_some()) {
        legend.add("target", Rgb::TARGET, Swatch::Cross);
    }
    let b = b.padded(0.06);
    let layout = Layout::new(
        fig.panels.len(),
        auto_columns(fig.panels.len(), fig.columns),
        fig.panel_size,
        fig.title.as_deref(),
        legend.entries,
    );
    write_scene(
        &ArmScene {
            fig,
            layout,
            x: b.x,
            y: b.y,
        },
        stem.as_ref(),
    )
}

impl Scene for ArmScene<'_> {
    fn size(&self) -> (u32, u32) {
        self.layout.size()
    }

    fn ranges(&self) -> Vec<[f64; 2]> {
        vec![self.x, self.y]
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        let cells = self.layout.split(root)?;
        for (i, (cell, panel)) in cells.iter().zip(&self.fig.panels).enumerate() {
            if panel.is_blank() {
                continue;
            }
            let axes = Axes {
                x: self.x,
                y: self.y,
                x_desc: &self.fig.x_label,
                y_desc: &self.fig.y_label,
                equal_aspect: true,
                y_fmt: None,
                mesh: true,
                y_labels: None,
                y_label_area: None,
            };
            let mut chart = panel_chart(cell, &panel.title, &axes)?;
            let color = panel.color.unwrap_or_else(|| palette(i)).rgb();
            let line = color.mix(self.fig.opacity).stroke_width(3);
            let joint = color.mix(self.fig.opacity.max(0.4)).filled();
            for arm in &panel.arms {
                let pts = arm.iter().map(|p| (p[0], p[1]));
                if self.fig.show_joints {
                    clip::circles(&mut chart, pts.clone(), 3, joint)?;
                }
                clip::line(&mut chart, pts, line)?;
            }
            // The base of the first posture, as a black square.
            if let Some(base) = panel
                .arms
                .iter()
                .filter_map(|a| a.first())
                .find(|p| p[0].is_finite() && p[1].is_finite())
                .filter(|p| clip::ClipBox::of(&chart).contains((p[0], p[1])))
            {
                chart.draw_series(std::iter::once(
                    EmptyElement::at((base[0], base[1]))
                        + Rectangle::new([(-5, -5), (5, 5)], BLACK.filled()),
                ))?;
            }
            if let Some(t) = panel.target {
                clip::draw_target(&mut chart, (t[0], t[1]))?;
            }
        }
        Ok(())
    }
}
