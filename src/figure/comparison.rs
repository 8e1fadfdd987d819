//! The demo's comparison figure: a grid of labelled panels, the RS input, the GS truth and
//! each method's output, each with its error map |output − truth| under it (viridis colour
//! map, dark = right, yellow = wrong) and the colour scale under the truth.
use plotters::prelude::*;

use super::{draw_error, text, to_image, FigureError};
use crate::image::{FloatImage, Transfer};

/// Errors at or above this display-value difference (of 1) are drawn in the top colour.
pub const ERROR_MAX: f32 = 0.25;
/// Intervals of the colour scale (0.05 each).
const TICKS: usize = 5;
/// Panels per row.
const COLUMNS: usize = 4;
const PAD: usize = 14;
const GAP: usize = 16;
const HEADER_H: usize = 40;
const TITLE_H: usize = 28;
/// Between a panel's image and its error map.
const INNER: usize = 6;
/// A cell is at least this wide, so its title fits over a small image.
const MIN_CELL_W: usize = 230;

/// One cell of the figure.
pub enum Cell<'a> {
    /// An image compared with the truth (an RS input or a method's output, linear light).
    Output {
        title: String,
        image: &'a FloatImage,
    },
    /// The truth itself, with the error colour scale where its error map would be.
    Truth { title: String },
}

/// The figure: `cells` left to right, [`COLUMNS`] a row, under a `heading`; images (linear,
/// the truth's size) are shown encoded with `transfer`, and errors are measured between those
/// display values, mean over R, G, B. Returns display values (save with `Transfer::Linear`).
pub fn comparison(
    heading: &str,
    truth: &FloatImage,
    cells: &[Cell<'_>],
    transfer: Transfer,
) -> Result<FloatImage, FigureError> {
    if cells.is_empty() {
        return Err(FigureError::NoCells);
    }
    let (w, h) = (truth.width(), truth.height());
    for c in cells {
        if let Cell::Output { title, image } = c {
            if image.width() != w || image.height() != h {
                return Err(FigureError::CellSize {
                    title: title.clone(),
                    width: image.width(),
                    height: image.height(),
                    truth_width: w,
                    truth_height: h,
                });
            }
        }
    }
    let cell_w = w.max(MIN_CELL_W);
    let cell_h = TITLE_H + 2 * h + INNER;
    let cols = cells.len().min(COLUMNS);
    let rows = cells.len().div_ceil(COLUMNS);
    let fig_w = 2 * PAD + cols * cell_w + (cols - 1) * GAP;
    let fig_h = HEADER_H + rows * cell_h + (rows - 1) * GAP + PAD;
    let mut buf = vec![255u8; fig_w * fig_h * 3];
    let display = |img: &FloatImage| -> FloatImage {
        let mut out = img.to_rgb();
        for v in out.data_mut() {
            *v = transfer.from_linear(*v).clamp(0.0, 1.0);
        }
        out
    };
    let shown_truth = display(truth);
    let mut put = |x: usize, y: usize, c: [u8; 3]| {
        let i = 3 * (y * fig_w + x);
        buf[i..i + 3].copy_from_slice(&c);
    };
    let code = |v: f32| (v * 255.0).round() as u8;
    // Where each cell goes: its top-left corner and that of its images (centred in the cell).
    let origin = |i: usize| {
        let (col, row) = (i % COLUMNS, i / COLUMNS);
        let x = PAD + col * (cell_w + GAP);
        let y = HEADER_H + row * (cell_h + GAP);
        (x, y, x + (cell_w - w) / 2, y + TITLE_H)
    };
    let bar = |v: f32| {
        let c = ViridisRGB::get_color_normalized(v.min(ERROR_MAX), 0.0, ERROR_MAX);
        [c.0, c.1, c.2]
    };
    // Colour bar geometry (in the truth cell's lower half).
    let bar_h = 18;
    for (i, cell) in cells.iter().enumerate() {
        let (_, _, ix, iy) = origin(i);
        let shown = match cell {
            Cell::Output { image, .. } => display(image),
            Cell::Truth { .. } => shown_truth.clone(),
        };
        for y in 0..h {
            for x in 0..w {
                let p = shown.pixel(x, y);
                put(ix + x, iy + y, [code(p[0]), code(p[1]), code(p[2])]);
            }
        }
        let ey = iy + h + INNER;
        match cell {
            Cell::Output { .. } => {
                for y in 0..h {
                    for x in 0..w {
                        let (a, b) = (shown.pixel(x, y), shown_truth.pixel(x, y));
                        let e = (0..3).map(|c| (a[c] - b[c]).abs()).sum::<f32>() / 3.0;
                        put(ix + x, ey + y, bar(e));
                    }
                }
            }
            Cell::Truth { .. } => {
                let (bx, by) = (ix + 8, ey + h / 2 - bar_h / 2);
                let bw = w.saturating_sub(16).max(2);
                for x in 0..bw {
                    let c = bar(ERROR_MAX * x as f32 / (bw - 1) as f32);
                    for y in 0..bar_h {
                        put(bx + x, by + y, c);
                    }
                }
            }
        }
    }
    {
        let root =
            BitMapBackend::with_buffer(&mut buf, (fig_w as u32, fig_h as u32)).into_drawing_area();
        root.draw_text(heading, &text(20, BLACK), (PAD as i32, 10))
            .map_err(draw_error)?;
        let centred = |px: u32| {
            text(px, BLACK).pos(plotters::style::text_anchor::Pos::new(
                plotters::style::text_anchor::HPos::Center,
                plotters::style::text_anchor::VPos::Top,
            ))
        };
        for (i, cell) in cells.iter().enumerate() {
            let (cx, cy, ix, iy) = origin(i);
            let title = match cell {
                Cell::Output { title, .. } | Cell::Truth { title } => title,
            };
            root.draw_text(
                title,
                &centred(17),
                ((cx + cell_w / 2) as i32, (cy + 5) as i32),
            )
            .map_err(draw_error)?;
            if let Cell::Truth { .. } = cell {
                let ey = iy + h + INNER;
                let (bx, by) = (ix + 8, ey + h / 2 - bar_h / 2);
                let bw = w.saturating_sub(16).max(2);
                root.draw(&Rectangle::new(
                    [
                        (bx as i32 - 1, by as i32 - 1),
                        ((bx + bw) as i32, (by + bar_h) as i32),
                    ],
                    BLACK,
                ))
                .map_err(draw_error)?;
                root.draw_text(
                    "error |output − truth| below each image",
                    &centred(13),
                    ((ix + w / 2) as i32, (by - 40) as i32),
                )
                .map_err(draw_error)?;
                root.draw_text(
                    "(display value, mean of R, G, B)",
                    &centred(13),
                    ((ix + w / 2) as i32, (by - 22) as i32),
                )
                .map_err(draw_error)?;
                for k in 0..=TICKS {
                    let v = ERROR_MAX * k as f32 / TICKS as f32;
                    let x = bx + (bw - 1) * k / TICKS;
                    root.draw(&PathElement::new(
                        vec![
                            (x as i32, (by + bar_h) as i32),
                            (x as i32, (by + bar_h + 4) as i32),
                        ],
                        BLACK,
                    ))
                    .map_err(draw_error)?;
                    let label = if k == TICKS {
                        format!("≥{v:.2}")
                    } else {
                        format!("{v:.2}")
                    };
                    root.draw_text(&label, &centred(12), (x as i32, (by + bar_h + 6) as i32))
                        .map_err(draw_error)?;
                }
            }
        }
        root.present().map_err(draw_error)?;
    }
    Ok(to_image(fig_w, fig_h, &buf))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn panels_their_error_maps_and_the_scale_are_drawn() {
        let truth = FloatImage::from_fn(64, 40, 3, |x, _, p| {
            p.fill(if x < 32 { 0.1 } else { 0.8 });
        })
        .unwrap();
        let mut wrong = truth.clone();
        for y in 0..40 {
            for x in 28..36 {
                wrong.pixel_mut(x, y).fill(0.9);
            }
        }
        let cells = [
            Cell::Output {
                title: "RS input 20.0 dB".into(),
                image: &wrong,
            },
            Cell::Truth {
                title: "GS truth".into(),
            },
            Cell::Output {
                title: "exact".into(),
                image: &truth,
            },
        ];
        let fig = comparison("test figure", &truth, &cells, Transfer::Linear).unwrap();
        let cell_w = MIN_CELL_W;
        assert_eq!(fig.width(), 2 * PAD + 3 * cell_w + 2 * GAP);
        assert_eq!(fig.height(), HEADER_H + TITLE_H + 2 * 40 + INNER + PAD);
        let (_, _, ix0, iy) = (0, 0, PAD + (cell_w - 64) / 2, HEADER_H + TITLE_H);
        let ey = iy + 40 + INNER;
        // The first panel shows the image as it is (linear transfer keeps the values).
        assert!((fig.pixel(ix0 + 2, iy + 2)[0] - 0.1).abs() < 0.01);
        // Its error map: dark (viridis 0) where it is right, bright where it is wrong.
        let right = fig.pixel(ix0 + 2, ey + 2);
        let bad = fig.pixel(ix0 + 30, ey + 2);
        assert!((right[0] - 68.0 / 255.0).abs() < 0.01, "{right:?}");
        assert!(bad[1] > 0.5, "{bad:?}");
        // The exact output's map is dark everywhere.
        let ix2 = PAD + 2 * (cell_w + GAP) + (cell_w - 64) / 2;
        assert!(fig.pixel(ix2 + 30, ey + 2)[1] < 0.05);
        // Titles are drawn: dark pixels in the title band of the first cell.
        let dark = (PAD..PAD + cell_w)
            .flat_map(|x| (HEADER_H..HEADER_H + TITLE_H).map(move |y| (x, y)))
            .filter(|&(x, y)| fig.pixel(x, y)[0] < 0.5)
            .count();
        assert!(dark > 50, "{dark}");
        // Mismatched sizes are refused.
        let small = FloatImage::filled(8, 8, 3, 0.0).unwrap();
        let e = comparison(
            "x",
            &truth,
            &[Cell::Output {
                title: "small".into(),
                image: &small,
            }],
            Transfer::Linear,
        );
        let e = e.unwrap_err().to_string();
        assert!(
            e.contains("\"small\": the image is 8×8, the truth 64×40"),
            "{e}"
        );
        assert!(matches!(
            comparison("x", &truth, &[], Transfer::Linear),
            Err(FigureError::NoCells)
        ));
    }
}
