//! Clipping in data space, so that nothing far outside the axes reaches the backend.
//!
//! plotters maps data to `i32` pixels, so a point millions of panel widths away from a
//! fixed axis range overflows, and it does not clip lines and polygons to the plotting
//! area, so they would spill over the axis labels. Every line and polygon is therefore
//! clipped to the visible ranges, and markers outside them are left out.

use plotters::prelude::*;

use crate::render::{Chart, DrawResult};
use crate::style::{Marker, Rgb};

/// The visible data ranges of a chart.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ClipBox {
    x: [f64; 2],
    y: [f64; 2],
}

impl ClipBox {
    pub fn of<DB: DrawingBackend>(chart: &Chart<'_, DB>) -> Self {
        let (x, y) = (chart.x_range(), chart.y_range());
        ClipBox {
            x: [x.start, x.end],
            y: [y.start, y.end],
        }
    }

    pub fn contains(&self, p: (f64, f64)) -> bool {
        p.0 >= self.x[0] && p.0 <= self.x[1] && p.1 >= self.y[0] && p.1 <= self.y[1]
    }

    pub fn clamp(&self, p: (f64, f64)) -> (f64, f64) {
        (
            p.0.clamp(self.x[0], self.x[1]),
            p.1.clamp(self.y[0], self.y[1]),
        )
    }

    /// Liang–Barsky: the part of segment `a`–`b` inside the box.
    fn segment(&self, a: (f64, f64), b: (f64, f64)) -> Option<((f64, f64), (f64, f64))> {
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let (mut t0, mut t1) = (0.0f64, 1.0f64);
        for (p, q) in [
            (-dx, a.0 - self.x[0]),
            (dx, self.x[1] - a.0),
            (-dy, a.1 - self.y[0]),
            (dy, self.y[1] - a.1),
        ] {
            if p == 0.0 {
                if q < 0.0 {
                    return None;
                }
            } else {
                let t = q / p;
                if p < 0.0 {
                    t0 = t0.max(t);
                } else {
                    t1 = t1.min(t);
                }
                if t0 > t1 {
                    return None;
                }
            }
        }
        Some((
            (a.0 + t0 * dx, a.1 + t0 * dy),
            (a.0 + t1 * dx, a.1 + t1 * dy),
        ))
    }

    /// The visible runs of a polyline; non-finite vertices break it.
    pub fn polyline(&self, pts: impl IntoIterator<Item = (f64, f64)>) -> Vec<Vec<(f64, f64)>> {
        let mut runs: Vec<Vec<(f64, f64)>> = Vec::new();
        let mut current: Vec<(f64, f64)> = Vec::new();
        let mut prev: Option<(f64, f64)> = None;
        let finish = |current: &mut Vec<(f64, f64)>, runs: &mut Vec<Vec<(f64, f64)>>| {
            if !current.is_empty() {
                runs.push(std::mem::take(current));
            }
        };
        for p in pts {
            if !(p.0.is_finite() && p.1.is_finite()) {
                finish(&mut current, &mut runs);
                prev = None;
                continue;
            }
            match prev {
                None => {
                    if self.contains(p) {
                        current.push(p);
                    }
                }
                Some(a) => match self.segment(a, p) {
                    Some((s, e)) => {
                        if current.is_empty() {
                            current.push(s);
                        } else if current.last() != Some(&s) {
                            finish(&mut current, &mut runs);
                            current.push(s);
                        }
                        current.push(e);
                        if e != p {
                            finish(&mut current, &mut runs);
                        }
                    }
                    None => finish(&mut current, &mut runs),
                },
            }
            prev = Some(p);
        }
        finish(&mut current, &mut runs);
        // A lone visible vertex draws nothing as a line.
        runs.retain(|r| r.len() > 1);
        runs
    }

    /// Sutherland–Hodgman: the polygon clipped to the box (non-finite vertices dropped).
    pub fn polygon(&self, pts: &[(f64, f64)]) -> Vec<(f64, f64)> {
        let mut poly: Vec<(f64, f64)> = pts
            .iter()
            .copied()
            .filter(|p| p.0.is_finite() && p.1.is_finite())
            .collect();
        type Edge = (fn(&ClipBox, (f64, f64)) -> bool, usize, f64);
        let edges: [Edge; 4] = [
            (|b, p| p.0 >= b.x[0], 0, self.x[0]),
            (|b, p| p.0 <= b.x[1], 0, self.x[1]),
            (|b, p| p.1 >= b.y[0], 1, self.y[0]),
            (|b, p| p.1 <= b.y[1], 1, self.y[1]),
        ];
        for (inside, axis, value) in edges {
            if poly.is_empty() {
                break;
            }
            let cut = |a: (f64, f64), b: (f64, f64)| {
                let (ac, bc) = if axis == 0 { (a.0, b.0) } else { (a.1, b.1) };
                let t = (value - ac) / (bc - ac);
                let p = (a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1));
                if axis == 0 {
                    (value, p.1)
                } else {
                    (p.0, value)
                }
            };
            let input = std::mem::take(&mut poly);
            let mut prev = *input.last().expect("non-empty");
            for &p in &input {
                match (inside(self, prev), inside(self, p)) {
                    (true, true) => poly.push(p),
                    (true, false) => poly.push(cut(prev, p)),
                    (false, true) => {
                        poly.push(cut(prev, p));
                        poly.push(p);
                    }
                    (false, false) => {}
                }
                prev = p;
            }
        }
        poly
    }
}

/// Draws a polyline, clipped; non-finite vertices break it.
pub(crate) fn line<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    pts: impl IntoIterator<Item = (f64, f64)>,
    style: ShapeStyle,
) -> DrawResult<DB> {
    let runs = ClipBox::of(chart).polyline(pts);
    chart.draw_series(runs.into_iter().map(|r| PathElement::new(r, style)))?;
    Ok(())
}

/// Draws a filled polygon, clipped.
pub(crate) fn polygon<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    pts: &[(f64, f64)],
    style: ShapeStyle,
) -> DrawResult<DB> {
    let poly = ClipBox::of(chart).polygon(pts);
    if poly.len() >= 3 {
        chart.draw_series(std::iter::once(Polygon::new(poly, style)))?;
    }
    Ok(())
}

/// Draws an axis-aligned rectangle, clipped.
pub(crate) fn rect<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    a: (f64, f64),
    b: (f64, f64),
    style: ShapeStyle,
) -> DrawResult<DB> {
    let bx = ClipBox::of(chart);
    if [a.0, a.1, b.0, b.1].iter().all(|v| v.is_finite()) {
        chart.draw_series(std::iter::once(Rectangle::new(
            [bx.clamp(a), bx.clamp(b)],
            style,
        )))?;
    }
    Ok(())
}

/// Draws circles of `r` pixels at the visible finite points.
pub(crate) fn circles<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    pts: impl IntoIterator<Item = (f64, f64)>,
    r: i32,
    style: ShapeStyle,
) -> DrawResult<DB> {
    let bx = ClipBox::of(chart);
    chart.draw_series(
        pts.into_iter()
            .filter(|p| p.0.is_finite() && p.1.is_finite() && bx.contains(*p))
            .map(|p| Circle::new(p, r, style)),
    )?;
    Ok(())
}

/// Draws a red target cross at a data coordinate (nothing if it is off the axes).
pub(crate) fn draw_target<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    at: (f64, f64),
) -> DrawResult<DB> {
    if ClipBox::of(chart).contains(at) {
        chart.draw_series(std::iter::once(Cross::new(
            at,
            7,
            Rgb::TARGET.rgb().stroke_width(2),
        )))?;
    }
    Ok(())
}

/// Draws markers at data coordinates, skipping non-finite points and those off the axes.
pub(crate) fn draw_points<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    points: &[(f64, f64)],
    marker: Marker,
    r: i32,
    color: Rgb,
    opacity: f64,
) -> DrawResult<DB> {
    let style = color.rgb().mix(opacity).filled();
    let bx = ClipBox::of(chart);
    let pts = points
        .iter()
        .copied()
        .filter(|&(x, y)| x.is_finite() && y.is_finite() && bx.contains((x, y)));
    match marker {
        Marker::Circle => {
            chart.draw_series(pts.map(|p| Circle::new(p, r, style)))?;
        }
        Marker::Square => {
            chart.draw_series(
                pts.map(|p| EmptyElement::at(p) + Rectangle::new([(-r, -r), (r, r)], style)),
            )?;
        }
        Marker::Triangle => {
            chart.draw_series(pts.map(|p| TriangleMarker::new(p, r + 1, style)))?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segments_are_clipped_to_the_box() {
        let b = ClipBox {
            x: [0.0, 1.0],
            y: [0.0, 1.0],
        };
        assert_eq!(
            b.segment((-1.0, 0.5), (2.0, 0.5)),
            Some(((0.0, 0.5), (1.0, 0.5)))
        );
        assert_eq!(b.segment((-1.0, 2.0), (-0.5, 3.0)), None);
        let runs = b.polyline(vec![
            (0.5, 0.5),
            (0.5, 1e12),
            (0.6, 0.5),
            (f64::NAN, 0.0),
            (0.1, 0.1),
            (0.2, 0.2),
        ]);
        assert_eq!(runs.len(), 3);
        assert_eq!(runs[0], vec![(0.5, 0.5), (0.5, 1.0)]);
        assert_eq!(runs[1].len(), 2);
        assert!((runs[1][0].1 - 1.0).abs() < 1e-12 && (runs[1][0].0 - 0.6).abs() < 1e-9);
        assert_eq!(runs[2], vec![(0.1, 0.1), (0.2, 0.2)]);
        assert!(runs.iter().flatten().all(|p| b.contains(*p)));
    }

    #[test]
    fn polygons_are_clipped_to_the_box() {
        let b = ClipBox {
            x: [0.0, 1.0],
            y: [0.0, 1.0],
        };
        let p = b.polygon(&[(-1.0, -1.0), (2.0, -1.0), (2.0, 2.0), (-1.0, 2.0)]);
        assert_eq!(p.len(), 4);
        assert!(p.iter().all(|q| b.contains(*q)));
        assert!(b.polygon(&[(5.0, 5.0), (6.0, 5.0), (6.0, 6.0)]).is_empty());
        let tri = b.polygon(&[(0.2, 0.2), (0.8, 0.2), (0.5, 0.8)]);
        assert_eq!(tri, vec![(0.2, 0.2), (0.8, 0.2), (0.5, 0.8)]);
    }
}
