//! Figures drawn with [plotters] on RGB bitmaps: line charts ([`chart`]: the training curves
//! and the axes of the `bench` plot, `crate::bench::suite::plot`) and the demo's comparison
//! figure ([`comparison`]). Text is set
//! in DejaVu Sans, embedded in the binary (`assets/fonts/`, Bitstream Vera licence beside it),
//! so no system font is needed.
use std::sync::Once;

use plotters::prelude::*;
use plotters::style::FontStyle;

use crate::image::FloatImage;

pub mod chart;
pub mod comparison;

/// The family name under which the embedded font is registered: plotters' default family, so
/// axis labels and captions find it without naming it.
pub const FONT: &str = "sans-serif";

static FONT_TTF: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// Registers the embedded font with plotters (once per process); call before drawing text.
pub fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The file is compiled in, so this fails only if it was replaced by something that is
        // not a TrueType font: a build defect, caught by the tests below.
        plotters::style::register_font(FONT, FontStyle::Normal, FONT_TTF)
            .unwrap_or_else(|_| panic!("assets/fonts/DejaVuSans.ttf is not a usable font"));
    });
}

/// A text style in the embedded font, `px` pixels high, in `colour`.
pub fn text(px: u32, colour: RGBColor) -> TextStyle<'static> {
    register_font();
    TextStyle {
        font: (FONT, px).into_font(),
        color: colour.to_backend_color(),
        pos: plotters::style::text_anchor::Pos::default(),
    }
}

/// An RGB colour from `[r, g, b]` display values in `[0, 1]`.
pub fn rgb(c: [f32; 3]) -> RGBColor {
    let q = |v: f32| (v.clamp(0.0, 1.0) * 255.0).round() as u8;
    RGBColor(q(c[0]), q(c[1]), q(c[2]))
}

/// An 8-bit RGB buffer (row-major, 3 bytes a pixel) as a 3-channel image of display values in
/// `[0, 1]` (save it with [`crate::image::Transfer::Linear`] to keep the codes as they are).
pub fn to_image(width: usize, height: usize, rgb: &[u8]) -> FloatImage {
    FloatImage::from_fn(width, height, 3, |x, y, p| {
        let i = 3 * (y * width + x);
        for c in 0..3 {
            p[c] = f32::from(rgb[i + c]) / 255.0;
        }
    })
    .expect("a figure has a non-zero size")
}

/// Why a figure could not be drawn.
#[derive(Debug, thiserror::Error)]
pub enum FigureError {
    /// plotters refused to draw. Its error type is generic over the backend (and borrows
    /// nothing useful beyond its message), so the message is kept as text.
    #[error("drawing a figure: {message}")]
    Draw { message: String },
    /// [`comparison::comparison`] was given no cell to draw.
    #[error("a comparison figure needs at least one cell")]
    NoCells,
    /// A comparison cell's image is not the size of the truth it is compared with.
    #[error(
        "comparison figure cell {title:?}: the image is {width}×{height}, the truth {truth_width}×{truth_height}"
    )]
    CellSize {
        title: String,
        width: usize,
        height: usize,
        truth_width: usize,
        truth_height: usize,
    },
}

/// A plotters drawing error as a [`FigureError::Draw`].
pub(crate) fn draw_error(e: impl std::fmt::Display) -> FigureError {
    FigureError::Draw {
        message: e.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_embedded_font_draws_text() {
        let (w, h) = (200u32, 40u32);
        let mut buf = vec![255u8; (w * h * 3) as usize];
        {
            let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
            root.draw_text("PSNR 31.2 dB", &text(20, BLACK), (4, 8))
                .unwrap();
            root.present().unwrap();
        }
        let dark = buf.chunks(3).filter(|p| p[0] < 128).count();
        assert!(dark > 100, "{dark} dark pixels");
        let img = to_image(w as usize, h as usize, &buf);
        assert_eq!(img.dims(), (200, 40, 3));
    }
}
