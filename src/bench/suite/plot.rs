//! The run-time-against-error plot of `evshutter bench`, drawn with plotters
//! ([`crate::figure`]): labelled axes, a legend, text in the embedded font.
use plotters::coord::Shift;
use plotters::prelude::*;

use super::{BenchSummary, Events};
use crate::correct::Method;
use crate::figure::chart::{bitmap, range, tick_label, Rgb, PANEL_H, PANEL_W};
use crate::figure::{draw_error, rgb, text, FigureError};
use crate::image::FloatImage;

/// The legend strip under the panels (two lines on a one-panel plot).
const LEGEND_H: u32 = 64;

fn colour(m: Method) -> Rgb {
    match m {
        Method::None => [0.45, 0.45, 0.45],
        Method::Integrate => [0.12, 0.47, 0.71],
        Method::Edi => [1.0, 0.5, 0.05],
        Method::Warp => [0.17, 0.63, 0.17],
        Method::Linear => [0.84, 0.15, 0.16],
        Method::Net => [0.58, 0.40, 0.74],
    }
}

/// One panel: PSNR against run time (log) of every setting in `points`; a filled disc for a
/// method's default setting, hollow squares for its other settings; a legend of the methods.
fn panel(
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    title: &str,
    points: &[&BenchSummary],
) -> Result<(), FigureError> {
    let (lx0, lx1) = range(points.iter().map(|p| p.runtime_ms.max(1e-3).log10()), 1.0);
    let (py0, py1) = range(points.iter().map(|p| p.psnr_db), 4.0);
    let (x0, x1) = (10f64.powf(lx0), 10f64.powf(lx1));
    let mut chart = ChartBuilder::on(area)
        .caption(title, text(20, BLACK))
        .margin(12)
        .x_label_area_size(48)
        .y_label_area_size(56)
        .build_cartesian_2d((x0..x1).log_scale(), py0..py1)
        .map_err(draw_error)?;
    chart
        .configure_mesh()
        .x_desc("run time per image, ms (log scale)")
        .y_desc("PSNR against the GS truth, dB")
        .x_label_formatter(&|v| tick_label(*v))
        .y_label_formatter(&|v| format!("{v:.0}"))
        .label_style(text(14, BLACK))
        .axis_desc_style(text(16, BLACK))
        .light_line_style(RGBColor(244, 244, 244))
        .bold_line_style(RGBColor(210, 210, 210))
        .draw()
        .map_err(draw_error)?;
    for m in Method::ALL {
        let col = rgb(colour(m));
        let of = |default: bool| {
            points
                .iter()
                .filter(move |p| p.setting.method == m && (p.label == "default") == default)
                .map(|p| (p.runtime_ms.max(1e-3), p.psnr_db))
        };
        chart
            .draw_series(of(false).map(|c| {
                EmptyElement::at(c) + Rectangle::new([(-5, -5), (5, 5)], col.stroke_width(2))
            }))
            .map_err(draw_error)?;
        chart
            .draw_series(of(true).map(|c| Circle::new(c, 7, col.filled())))
            .map_err(draw_error)?;
    }
    Ok(())
}

/// The plot of `summary`: one panel per event sensor present (noisy first).
pub fn runtime_psnr(summary: &[BenchSummary]) -> Result<FloatImage, FigureError> {
    let sensors: Vec<Events> = [Events::Noisy, Events::Clean]
        .into_iter()
        .filter(|e| summary.iter().any(|s| s.events == *e))
        .collect();
    let panels = sensors.len().max(1);
    let width = PANEL_W * panels as u32;
    bitmap(width, PANEL_H + LEGEND_H, |root| {
        let (top, bottom) = root.split_vertically(PANEL_H);
        let areas = top.split_evenly((1, panels));
        for (e, area) in sensors.iter().zip(&areas) {
            let points: Vec<&BenchSummary> = summary.iter().filter(|s| s.events == *e).collect();
            let title = format!("{} events, mean over the scenes", e.name());
            panel(area, &title, &points)?;
        }
        legend(&bottom, width)
    })
}

/// Under the panels: a disc per method, then what filled discs and hollow squares mean;
/// entries left to right, wrapping to a second line on a one-panel plot.
fn legend(area: &DrawingArea<BitMapBackend<'_>, Shift>, width: u32) -> Result<(), FigureError> {
    let style = text(15, BLACK);
    let entries: Vec<(String, RGBColor, bool)> = Method::ALL
        .into_iter()
        .map(|m| (m.name().to_string(), rgb(colour(m)), true))
        .chain([
            ("default setting".to_string(), BLACK, true),
            (
                "other settings (C, tile, skip, search)".to_string(),
                BLACK,
                false,
            ),
        ])
        .collect();
    let (mut x, mut y) = (70i32, 10i32);
    for (label, col, filled) in entries {
        let (tw, _) = area
            .estimate_text_size(&label, &style)
            .map_err(draw_error)?;
        let w = 22 + tw as i32 + 26;
        if x + w > width as i32 {
            x = 70;
            y += 26;
        }
        if filled {
            area.draw(&Circle::new((x + 7, y + 9), 7, col.filled()))
                .map_err(draw_error)?;
        } else {
            area.draw(&Rectangle::new(
                [(x + 2, y + 4), (x + 12, y + 14)],
                col.stroke_width(2),
            ))
            .map_err(draw_error)?;
        }
        area.draw_text(&label, &style, (x + 22, y + 1))
            .map_err(draw_error)?;
        x += w;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bench::suite::{settings, Setting};

    #[test]
    fn plots_have_their_size_and_ink() {
        let summary: Vec<BenchSummary> = settings(false)
            .into_iter()
            .enumerate()
            .flat_map(|(i, setting): (usize, Setting)| {
                [Events::Noisy, Events::Clean].map(|events| BenchSummary {
                    events,
                    setting,
                    label: setting.label(),
                    scenes: 2,
                    psnr_db: 25.0 + i as f64 * 0.3,
                    ssim: 0.9,
                    gain_db: 0.0,
                    runtime_ms: 0.5 * (1 + i) as f64,
                })
            })
            .collect();
        let img = runtime_psnr(&summary).unwrap();
        assert_eq!(
            img.dims(),
            (2 * PANEL_W as usize, (PANEL_H + LEGEND_H) as usize, 3)
        );
        let ink = img.data().chunks(3).filter(|p| p[0] < 0.5).count();
        assert!(ink > 2000, "{ink}");
        let one = runtime_psnr(&summary[..1]).unwrap();
        assert_eq!(one.width(), PANEL_W as usize);
    }
}
