//! Shared machinery: output files, grid layout, legends, axes and bounds.

use std::ffi::OsString;
use std::path::{Path, PathBuf};

use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::style::{ensure_font, Marker, Rgb, FONT};
use crate::ticks::{fmt_tick, light_ticks, nice_ticks};
use crate::PlotError;

/// The two files a figure function wrote.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Written {
    /// `stem.png`, a raster image.
    pub png: PathBuf,
    /// `stem.svg`, a vector image whose text is `<text>` elements in `sans-serif`.
    pub svg: PathBuf,
}

pub(crate) type DrawResult<DB> =
    Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;
pub(crate) type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<Axis, Axis>>;

/// An f64 axis with tick positions of our own ([`nice_ticks`]): plotters' generator drops
/// the last tick when its running sum overshoots by a rounding error. (plotters'
/// `WithKeyPoints` would do, but offers no label formatter for f64 axes.)
pub(crate) struct Axis {
    inner: RangedCoordf64,
    ticks: Vec<f64>,
    light: Vec<f64>,
}

impl Axis {
    fn new(r: [f64; 2], max_ticks: usize) -> Self {
        let ticks = nice_ticks(r, max_ticks);
        let light = light_ticks(&ticks, r);
        Axis {
            inner: (r[0]..r[1]).into(),
            ticks,
            light,
        }
    }
}

impl Ranged for Axis {
    type FormatOption = plotters::coord::ranged1d::DefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        self.inner.map(value, limit)
    }

    fn key_points<Hint: plotters::coord::ranged1d::KeyPointHint>(&self, hint: Hint) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            self.light.clone()
        } else {
            self.ticks.clone()
        }
    }

    fn range(&self) -> std::ops::Range<f64> {
        self.inner.range()
    }
}

/// A validated figure that can draw itself on any backend.
pub(crate) trait Scene {
    fn size(&self) -> (u32, u32);
    /// Every axis range the scene will use, checked before drawing.
    fn ranges(&self) -> Vec<[f64; 2]>;
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB>;
}

fn with_suffix(stem: &Path, ext: &str) -> PathBuf {
    let mut s: OsString = stem.as_os_str().to_owned();
    s.push(".");
    s.push(ext);
    PathBuf::from(s)
}

fn render_err<E: std::error::Error + Send + Sync>(e: DrawingAreaErrorKind<E>) -> PlotError {
    PlotError::Render(e.to_string())
}

/// Draws `scene` twice, into an SVG string and an RGB buffer, and writes both files.
pub(crate) fn write_scene<S: Scene>(scene: &S, stem: &Path) -> Result<Written, PlotError> {
    ensure_font()?;
    let (w, h) = scene.size();
    if w == 0 || h == 0 || w > 16_000 || h > 16_000 {
        return Err(PlotError::invalid(
            "figure size",
            format!("{w}x{h} px; use fewer panels or smaller panels"),
        ));
    }
    for r in scene.ranges() {
        let span = r[1] - r[0];
        if !(r[0].is_finite() && r[1].is_finite() && span.is_finite() && span > 0.0) {
            return Err(PlotError::invalid(
                "axis range",
                format!(
                    "[{}, {}] cannot be drawn; the data span too many orders of magnitude \
                     (keep values within about ±1e300) or give a fixed range",
                    r[0], r[1]
                ),
            ));
        }
    }
    let png = with_suffix(stem, "png");
    let svg = with_suffix(stem, "svg");

    let mut svg_text = String::new();
    {
        let root = SVGBackend::with_string(&mut svg_text, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(render_err)?;
        scene.draw(&root).map_err(render_err)?;
        root.present().map_err(render_err)?;
    }
    let mut buf = vec![255u8; w as usize * h as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(render_err)?;
        scene.draw(&root).map_err(render_err)?;
        root.present().map_err(render_err)?;
    }
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| PlotError::Io { path, source }
    };
    // Encoded in memory, then written through the atomic path: a kill or a full disk
    // leaves each figure whole or absent, never truncated.
    let mut png_bytes = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut png_bytes, w, h);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let to_io = |e: png::EncodingError| match e {
            png::EncodingError::IoError(e) => e,
            other => std::io::Error::other(other.to_string()),
        };
        let mut writer = enc.write_header().map_err(to_io).map_err(io(&png))?;
        writer
            .write_image_data(&buf)
            .map_err(to_io)
            .map_err(io(&png))?;
        writer.finish().map_err(to_io).map_err(io(&png))?;
    }
    empowered_io::write_atomic(&png, &png_bytes).map_err(io(&png))?;
    empowered_io::write_atomic(&svg, svg_text.as_bytes()).map_err(io(&svg))?;
    Ok(Written { png, svg })
}

// ---------------------------------------------------------------- text styles

pub(crate) const TITLE_SIZE: u32 = 22;
pub(crate) const PANEL_TITLE_SIZE: u32 = 17;
pub(crate) const TICK_SIZE: u32 = 13;
pub(crate) const DESC_SIZE: u32 = 15;
pub(crate) const LEGEND_SIZE: u32 = 15;

pub(crate) fn font(size: u32) -> TextStyle<'static> {
    (FONT, size).into_font().color(&BLACK)
}

/// The largest font size up to `size` (but at least 9) at which `text` fits `width`.
pub(crate) fn fitting_size(text: &str, size: u32, width: u32) -> u32 {
    let w = text_width(text, size);
    if w <= width || w == 0 {
        size
    } else {
        ((size as u64 * width as u64 / w as u64) as u32).max(9)
    }
}

pub(crate) fn text_width(text: &str, size: u32) -> u32 {
    (FONT, size)
        .into_font()
        .box_size(text)
        .map(|(w, _)| w)
        .unwrap_or((text.chars().count() as u32) * size * 6 / 10)
}

// ---------------------------------------------------------------- legend

/// What a legend entry's swatch looks like.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Swatch {
    Line,
    Band,
    Marker(Marker),
    Cross,
}

#[derive(Debug, Clone, PartialEq)]
pub(crate) struct LegendEntry {
    pub label: String,
    pub color: Rgb,
    pub swatch: Swatch,
}

/// Collects legend entries, keeping the first of each label.
#[derive(Debug, Default)]
pub(crate) struct Legend {
    pub entries: Vec<LegendEntry>,
}

impl Legend {
    pub fn add(&mut self, label: &str, color: Rgb, swatch: Swatch) {
        if label.is_empty() || self.entries.iter().any(|e| e.label == label) {
            return;
        }
        self.entries.push(LegendEntry {
            label: label.to_string(),
            color,
            swatch,
        });
    }
}

const SWATCH_W: u32 = 28;
const ENTRY_GAP: u32 = 26;
const LEGEND_ROW_H: u32 = 26;

fn entry_width(e: &LegendEntry) -> u32 {
    SWATCH_W + 8 + text_width(&e.label, LEGEND_SIZE)
}

/// Greedy line breaking of the legend entries into rows no wider than `width`.
fn legend_rows(entries: &[LegendEntry], width: u32) -> Vec<Vec<&LegendEntry>> {
    let mut rows: Vec<Vec<&LegendEntry>> = Vec::new();
    let mut used = 0;
    for e in entries {
        let w = entry_width(e);
        match rows.last_mut() {
            Some(row) if used + ENTRY_GAP + w <= width => {
                row.push(e);
                used += ENTRY_GAP + w;
            }
            _ => {
                rows.push(vec![e]);
                used = w;
            }
        }
    }
    rows
}

fn legend_height(entries: &[LegendEntry], width: u32) -> u32 {
    if entries.is_empty() {
        0
    } else {
        legend_rows(entries, width.saturating_sub(40)).len() as u32 * LEGEND_ROW_H + 16
    }
}

fn draw_swatch<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    e: &LegendEntry,
    x: i32,
    y: i32,
) -> DrawResult<DB> {
    let c = e.color.rgb();
    let w = SWATCH_W as i32;
    match e.swatch {
        Swatch::Line => area.draw(&PathElement::new(
            vec![(x, y), (x + w, y)],
            c.stroke_width(3),
        )),
        Swatch::Band => {
            area.draw(&Rectangle::new(
                [(x, y - 7), (x + w, y + 7)],
                c.mix(0.2).filled(),
            ))?;
            area.draw(&PathElement::new(
                vec![(x, y), (x + w, y)],
                c.stroke_width(3),
            ))
        }
        Swatch::Marker(m) => draw_marker(area, m, (x + w / 2, y), 5, c.filled()),
        Swatch::Cross => area.draw(&Cross::new((x + w / 2, y), 6, c.stroke_width(2))),
    }
}

/// Draws a marker centred at a backend coordinate of `area`.
pub(crate) fn draw_marker<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    marker: Marker,
    at: (i32, i32),
    r: i32,
    style: ShapeStyle,
) -> DrawResult<DB> {
    match marker {
        Marker::Circle => area.draw(&Circle::new(at, r, style)),
        Marker::Square => area.draw(&Rectangle::new(
            [(at.0 - r, at.1 - r), (at.0 + r, at.1 + r)],
            style,
        )),
        Marker::Triangle => area.draw(&TriangleMarker::new(at, r + 1, style)),
    }
}

fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    entries: &[LegendEntry],
) -> DrawResult<DB> {
    let (w, _) = area.dim_in_pixel();
    let style = font(LEGEND_SIZE).pos(Pos::new(HPos::Left, VPos::Center));
    for (r, row) in legend_rows(entries, w.saturating_sub(40))
        .iter()
        .enumerate()
    {
        let total: u32 =
            row.iter().map(|e| entry_width(e)).sum::<u32>() + ENTRY_GAP * (row.len() as u32 - 1);
        let mut x = (w.saturating_sub(total) / 2) as i32;
        let y = 8 + (r as u32 * LEGEND_ROW_H + LEGEND_ROW_H / 2) as i32;
        for e in row {
            draw_swatch(area, e, x, y)?;
            area.draw_text(&e.label, &style, (x + SWATCH_W as i32 + 8, y))?;
            x += (entry_width(e) + ENTRY_GAP) as i32;
        }
    }
    Ok(())
}

// ---------------------------------------------------------------- grid layout

/// A figure title on top, a grid of equal cells, and a legend strip at the bottom.
#[derive(Debug, Clone)]
pub(crate) struct Layout {
    pub rows: usize,
    pub cols: usize,
    pub cell: (u32, u32),
    pub title: Option<String>,
    pub legend: Vec<LegendEntry>,
    title_h: u32,
    legend_h: u32,
}

/// Columns for `n` panels: the requested number, or up to four in a row.
pub(crate) fn auto_columns(n: usize, requested: usize) -> usize {
    if requested > 0 {
        return requested.min(n.max(1));
    }
    if n <= 4 {
        n.max(1)
    } else {
        let rows = n.div_ceil(4);
        n.div_ceil(rows)
    }
}

impl Layout {
    pub fn new(
        n: usize,
        cols: usize,
        cell: [u32; 2],
        title: Option<&str>,
        legend: Vec<LegendEntry>,
    ) -> Self {
        let cols = cols.max(1);
        let rows = n.div_ceil(cols).max(1);
        let width = cell[0] * cols as u32;
        let title = title.filter(|t| !t.is_empty()).map(str::to_string);
        let title_h = if title.is_some() { TITLE_SIZE + 18 } else { 6 };
        let legend_h = legend_height(&legend, width);
        Layout {
            rows,
            cols,
            cell: (cell[0], cell[1]),
            title,
            legend,
            title_h,
            legend_h,
        }
    }

    pub fn size(&self) -> (u32, u32) {
        (
            self.cell.0 * self.cols as u32,
            self.title_h + self.cell.1 * self.rows as u32 + self.legend_h,
        )
    }

    /// Draws title and legend; returns the cells in row-major order.
    pub fn split<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
    ) -> Result<Vec<DrawingArea<DB, Shift>>, DrawingAreaErrorKind<DB::ErrorType>> {
        let (top, rest) = root.split_vertically(self.title_h);
        if let Some(t) = &self.title {
            let (w, _) = top.dim_in_pixel();
            top.draw_text(
                t,
                &font(fitting_size(t, TITLE_SIZE, w.saturating_sub(16)))
                    .pos(Pos::new(HPos::Center, VPos::Center)),
                ((w / 2) as i32, (self.title_h / 2 + 2) as i32),
            )?;
        }
        let grid_h = self.cell.1 * self.rows as u32;
        let (grid, legend) = rest.split_vertically(grid_h);
        if !self.legend.is_empty() {
            draw_legend(&legend, &self.legend)?;
        }
        Ok(grid.split_evenly((self.rows, self.cols)))
    }
}

// ---------------------------------------------------------------- bounds and axes

/// An axis-aligned bounding box that ignores non-finite points.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Bounds {
    pub x: [f64; 2],
    pub y: [f64; 2],
}

impl Bounds {
    pub fn empty() -> Self {
        Bounds {
            x: [f64::INFINITY, f64::NEG_INFINITY],
            y: [f64::INFINITY, f64::NEG_INFINITY],
        }
    }

    pub fn is_empty(&self) -> bool {
        self.x[0] > self.x[1] || self.y[0] > self.y[1]
    }

    pub fn include(&mut self, x: f64, y: f64) {
        if x.is_finite() && y.is_finite() {
            self.x = [self.x[0].min(x), self.x[1].max(x)];
            self.y = [self.y[0].min(y), self.y[1].max(y)];
        }
    }

    pub fn include_y(&mut self, y: f64) {
        if y.is_finite() {
            self.y = [self.y[0].min(y), self.y[1].max(y)];
        }
    }

    pub fn union(&mut self, other: &Bounds) {
        if !other.is_empty() {
            self.include(other.x[0], other.y[0]);
            self.include(other.x[1], other.y[1]);
        }
    }

    /// Pads each side by `frac` of the span and makes degenerate spans non-zero.
    pub fn padded(&self, frac: f64) -> Bounds {
        if self.is_empty() {
            return Bounds {
                x: [0.0, 1.0],
                y: [0.0, 1.0],
            };
        }
        Bounds {
            x: pad_range(self.x, frac),
            y: pad_range(self.y, frac),
        }
    }
}

pub(crate) fn pad_range(r: [f64; 2], frac: f64) -> [f64; 2] {
    let span = r[1] - r[0];
    // Spans below ~1e-9 of the magnitude are beyond what the axes can resolve.
    if span <= 1e-9 * r[0].abs().max(r[1].abs()) || span < 1e-200 {
        let d = (r[0].abs() * 0.1).max(1e-3);
        return [r[0] - d, r[1] + d];
    }
    [r[0] - frac * span, r[1] + frac * span]
}

/// Widens one of the ranges so that one data unit is as many pixels on both axes.
pub(crate) fn equalize(x: [f64; 2], y: [f64; 2], px: (u32, u32)) -> ([f64; 2], [f64; 2]) {
    let (pw, ph) = (px.0.max(1) as f64, px.1.max(1) as f64);
    let sx = (x[1] - x[0]) / pw;
    let sy = (y[1] - y[0]) / ph;
    if sx > sy {
        let c = 0.5 * (y[0] + y[1]);
        let half = 0.5 * sx * ph;
        (x, [c - half, c + half])
    } else {
        let c = 0.5 * (x[0] + x[1]);
        let half = 0.5 * sy * pw;
        ([c - half, c + half], y)
    }
}

/// Axis settings of one panel.
pub(crate) struct Axes<'s> {
    pub x: [f64; 2],
    pub y: [f64; 2],
    pub x_desc: &'s str,
    pub y_desc: &'s str,
    pub equal_aspect: bool,
    pub y_fmt: Option<&'s dyn Fn(&f64) -> String>,
    /// Draw tick labels and grid (false for projections without meaningful axes).
    pub mesh: bool,
    /// At most this many y tick labels (default 7).
    pub y_labels: Option<usize>,
    /// Width of the y label area in pixels (default 74).
    pub y_label_area: Option<u32>,
}

const MARGIN: u32 = 8;
const X_LABEL_AREA: u32 = 48;
const Y_LABEL_AREA: u32 = 74;

/// Draws the panel title and the axes; returns the chart to draw data on.
pub(crate) fn panel_chart<'a, DB: DrawingBackend>(
    cell: &'a DrawingArea<DB, Shift>,
    title: &str,
    axes: &Axes<'_>,
) -> Result<Chart<'a, DB>, DrawingAreaErrorKind<DB::ErrorType>> {
    let y_area = axes.y_label_area.unwrap_or(Y_LABEL_AREA);
    let title_size = fitting_size(
        title,
        PANEL_TITLE_SIZE,
        cell.dim_in_pixel().0.saturating_sub(24),
    );
    let build = |x: [f64; 2], y: [f64; 2]| {
        let mut b = ChartBuilder::on(cell);
        b.margin(MARGIN).margin_right(MARGIN + 12);
        if !title.is_empty() {
            b.caption(title, font(title_size));
        }
        if axes.mesh {
            b.x_label_area_size(X_LABEL_AREA).y_label_area_size(y_area);
        }
        b.build_cartesian_2d(Axis::new(x, 7), Axis::new(y, axes.y_labels.unwrap_or(7)))
    };
    let (mut x, mut y) = (axes.x, axes.y);
    if axes.equal_aspect {
        // Measure the plotting area on a throw-away chart without a caption.
        let mut b = ChartBuilder::on(cell);
        b.margin(MARGIN).margin_right(MARGIN + 12);
        if axes.mesh {
            b.x_label_area_size(X_LABEL_AREA).y_label_area_size(y_area);
        }
        let probe = b.build_cartesian_2d(0f64..1f64, 0f64..1f64)?;
        let (pw, ph) = probe.plotting_area().dim_in_pixel();
        let caption_h = if title.is_empty() {
            0
        } else {
            // `DrawingArea::titled` reserves the text height plus twice its padding.
            let th = cell.estimate_text_size(title, &font(title_size))?.1;
            th + 2 * (th / 2).min(5)
        };
        let (ex, ey) = equalize(x, y, (pw, ph.saturating_sub(caption_h)));
        // Keep the unequal ranges if widening overflowed (spans near f64::MAX).
        if ex.iter().chain(&ey).all(|v| v.is_finite())
            && (ex[1] - ex[0]).is_finite()
            && (ey[1] - ey[0]).is_finite()
        {
            (x, y) = (ex, ey);
        }
    }
    let mut chart = build(x, y)?;
    if axes.mesh {
        let mut mesh = chart.configure_mesh();
        mesh.x_desc(axes.x_desc)
            .y_desc(axes.y_desc)
            .label_style(font(TICK_SIZE))
            .axis_desc_style(font(DESC_SIZE))
            .light_line_style(RGBColor(235, 235, 235))
            .bold_line_style(RGBColor(215, 215, 215))
            .max_light_lines(1)
            .x_labels(7)
            .y_labels(axes.y_labels.unwrap_or(7))
            .x_label_formatter(&fmt_tick);
        let default_fmt = fmt_tick;
        mesh.y_label_formatter(axes.y_fmt.unwrap_or(&default_fmt));
        mesh.draw()?;
    } else {
        chart.plotting_area().draw(&Rectangle::new(
            [(x[0], y[0]), (x[1], y[1])],
            RGBColor(200, 200, 200).stroke_width(1),
        ))?;
    }
    Ok(chart)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stems_get_suffixes_appended() {
        assert_eq!(
            with_suffix(Path::new("a/fig5.1"), "png"),
            PathBuf::from("a/fig5.1.png")
        );
        assert_eq!(
            with_suffix(Path::new("fig"), "svg"),
            PathBuf::from("fig.svg")
        );
    }

    #[test]
    fn equalize_gives_equal_units_per_pixel() {
        let (x, y) = equalize([0.0, 4.0], [0.0, 1.0], (400, 200));
        assert_eq!(x, [0.0, 4.0]);
        assert!(((y[1] - y[0]) / 200.0 - 4.0 / 400.0).abs() < 1e-12);
        assert!((0.5 * (y[0] + y[1]) - 0.5).abs() < 1e-12);
        let (x, y) = equalize([0.0, 1.0], [0.0, 4.0], (400, 200));
        assert_eq!(y, [0.0, 4.0]);
        assert!(((x[1] - x[0]) / 400.0 - 4.0 / 200.0).abs() < 1e-12);
    }

    #[test]
    fn bounds_ignore_non_finite_points_and_pad_degenerate_spans() {
        let mut b = Bounds::empty();
        assert!(b.is_empty());
        b.include(1.0, 2.0);
        b.include(f64::NAN, 5.0);
        let p = b.padded(0.1);
        assert!(p.x[0] < 1.0 && p.x[1] > 1.0 && p.y[0] < 2.0 && p.y[1] > 2.0);
    }

    #[test]
    fn automatic_columns_wrap_after_four() {
        assert_eq!(auto_columns(1, 0), 1);
        assert_eq!(auto_columns(4, 0), 4);
        assert_eq!(auto_columns(5, 0), 3);
        assert_eq!(auto_columns(8, 0), 4);
        assert_eq!(auto_columns(9, 0), 3);
        assert_eq!(auto_columns(3, 7), 3);
        assert_eq!(auto_columns(6, 2), 2);
    }

    #[test]
    fn legends_wrap_into_rows_and_skip_duplicates() {
        let mut l = Legend::default();
        for i in 0..12 {
            l.add(&format!("setting number {i}"), Rgb::BLACK, Swatch::Line);
        }
        l.add("setting number 0", Rgb::GREY, Swatch::Band);
        l.add("", Rgb::GREY, Swatch::Band);
        assert_eq!(l.entries.len(), 12);
        ensure_font().unwrap();
        assert!(legend_rows(&l.entries, 600).len() > 1);
        assert_eq!(legend_rows(&l.entries, 100_000).len(), 1);
    }
}
