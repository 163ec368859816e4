//! Colours, markers and the embedded font.

use std::sync::OnceLock;

use plotters::style::{FontStyle, RGBColor};

use crate::PlotError;

/// An opaque sRGB colour.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Rgb(pub u8, pub u8, pub u8);

impl Rgb {
    /// The red of target crosses.
    pub const TARGET: Rgb = Rgb(214, 39, 40);
    /// Black.
    pub const BLACK: Rgb = Rgb(0, 0, 0);
    /// A neutral grey.
    pub const GREY: Rgb = Rgb(127, 127, 127);

    pub(crate) fn rgb(self) -> RGBColor {
        RGBColor(self.0, self.1, self.2)
    }
}

/// The colours given to settings in order (the "tab10" colours without red, which is
/// kept for targets).
pub const PALETTE: [Rgb; 9] = [
    Rgb(31, 119, 180),
    Rgb(255, 127, 14),
    Rgb(44, 160, 44),
    Rgb(148, 103, 189),
    Rgb(140, 86, 75),
    Rgb(227, 119, 194),
    Rgb(127, 127, 127),
    Rgb(188, 189, 34),
    Rgb(23, 190, 207),
];

/// The colour of the `i`-th setting (cycling through [`PALETTE`]).
///
/// Every figure colours its `i`-th series, panel or group with `palette(i)` unless the
/// caller sets a colour, so a setting keeps its colour across figures when the settings
/// are always given in the same order.
///
/// ```
/// use empowered_plot::{palette, PALETTE};
/// assert_eq!(palette(0), PALETTE[0]);
/// assert_eq!(palette(PALETTE.len()), PALETTE[0]);
/// ```
pub fn palette(i: usize) -> Rgb {
    PALETTE[i % PALETTE.len()]
}

/// The marker drawn for each point of a point set.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Marker {
    /// A filled circle.
    #[default]
    Circle,
    /// A filled square.
    Square,
    /// A filled triangle.
    Triangle,
}

/// The font family name under which the embedded font is registered.
pub(crate) const FONT: &str = "sans-serif";

static FONT_BYTES: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// Registers the embedded DejaVu Sans for the bitmap backend (once per process).
pub(crate) fn ensure_font() -> Result<(), PlotError> {
    static OK: OnceLock<bool> = OnceLock::new();
    let ok = *OK.get_or_init(|| {
        [FontStyle::Normal, FontStyle::Bold, FontStyle::Italic]
            .into_iter()
            .all(|style| plotters::style::register_font(FONT, style, FONT_BYTES).is_ok())
    });
    if ok {
        Ok(())
    } else {
        Err(PlotError::Font)
    }
}
