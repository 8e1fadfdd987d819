//! The run-time-against-error plot of `evshutter bench` and the training curves, drawn with
//! plotters ([`crate::figure`]): labelled axes, a legend, text in the embedded font.
use plotters::coord::Shift;
use plotters::prelude::*;

use super::{BenchSummary, Events};
use crate::correct::Method;
use crate::figure::{draw_error, rgb, text, to_image};
use crate::image::FloatImage;

const PANEL_W: u32 = 640;
const PANEL_H: u32 = 480;
/// The legend strip under the panels (two lines on a one-panel plot).
const LEGEND_H: u32 = 64;

pub type Rgb = [f32; 3];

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

/// Axis range of `v` padded by 5 %, at least `min_span` wide.
fn range(v: impl Iterator<Item = f64>, min_span: f64) -> (f64, f64) {
    let (lo, hi) = v
        .filter(|x| x.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(x), b.max(x))
        });
    if !lo.is_finite() {
        return (0.0, min_span);
    }
    let mid = 0.5 * (lo + hi);
    let half = (0.5 * (hi - lo)).max(0.5 * min_span) * 1.05;
    (mid - half, mid + half)
}

fn tick_label(v: f64) -> String {
    if v >= 10.0 {
        format!("{v:.0}")
    } else if v >= 1.0 {
        format!("{v:.1}")
    } else {
        let s = format!("{v:.3}");
        s.trim_end_matches('0').to_string()
    }
}

/// A white RGB bitmap of `w`×`h` drawn by `draw`, as display values.
fn bitmap(
    w: u32,
    h: u32,
    draw: impl FnOnce(&DrawingArea<BitMapBackend<'_>, Shift>) -> anyhow::Result<()>,
) -> anyhow::Result<FloatImage> {
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        draw(&root)?;
        root.present().map_err(draw_error)?;
    }
    Ok(to_image(w as usize, h as usize, &buf))
}

/// One panel: PSNR against run time (log) of every setting in `points`; a filled disc for a
/// method's default setting, hollow squares for its other settings; a legend of the methods.
fn panel(
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    title: &str,
    points: &[&BenchSummary],
) -> anyhow::Result<()> {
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
pub fn runtime_psnr(summary: &[BenchSummary]) -> anyhow::Result<FloatImage> {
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
fn legend(area: &DrawingArea<BitMapBackend<'_>, Shift>, width: u32) -> anyhow::Result<()> {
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

/// One line of a [`line_chart`]: a label, a colour and (x, y) points in x order.
pub struct Series<'a> {
    pub label: &'a str,
    pub colour: Rgb,
    pub points: Vec<(f64, f64)>,
}

/// A labelled line chart (the training curves): series drawn as polylines with a legend, the
/// y axis optionally logarithmic.
pub fn line_chart(
    title: &str,
    x_label: &str,
    y_label: &str,
    log_y: bool,
    series: &[Series<'_>],
) -> anyhow::Result<FloatImage> {
    // The y axis is drawn in log10 units where `log_y`, with its labels shown as values.
    let ty = |v: f64| if log_y { v.max(1e-9).log10() } else { v };
    let all = || series.iter().flat_map(|s| s.points.iter());
    let (lx0, lx1) = range(all().map(|p| p.0), 1.0);
    let (ly0, ly1) = range(all().map(|p| ty(p.1)), if log_y { 0.3 } else { 1.0 });
    bitmap(PANEL_W, PANEL_H, |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(title, text(20, BLACK))
            .margin(12)
            .x_label_area_size(48)
            .y_label_area_size(64)
            .build_cartesian_2d(lx0..lx1, ly0..ly1)
            .map_err(draw_error)?;
        let y_fmt = |v: &f64| {
            let shown = if log_y { 10f64.powf(*v) } else { *v };
            if shown.abs() >= 10.0 {
                format!("{shown:.1}")
            } else {
                format!("{shown:.3}")
            }
        };
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc(if log_y {
                format!("{y_label} (log scale)")
            } else {
                y_label.to_string()
            })
            .x_label_formatter(&|v| format!("{:.0}", v.max(0.0)))
            .y_label_formatter(&y_fmt)
            .label_style(text(14, BLACK))
            .axis_desc_style(text(16, BLACK))
            .light_line_style(RGBColor(244, 244, 244))
            .bold_line_style(RGBColor(210, 210, 210))
            .draw()
            .map_err(draw_error)?;
        for s in series {
            let col = rgb(s.colour);
            let pts: Vec<(f64, f64)> = s
                .points
                .iter()
                .filter(|p| p.0.is_finite() && p.1.is_finite())
                .map(|&(x, y)| (x, ty(y)))
                .collect();
            chart
                .draw_series(LineSeries::new(pts.iter().copied(), col.stroke_width(2)))
                .map_err(draw_error)?
                .label(s.label)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x - 8, y), (x + 8, y)], col.stroke_width(3))
                });
            if pts.len() < 40 {
                chart
                    .draw_series(pts.iter().map(|&p| Circle::new(p, 3, col.filled())))
                    .map_err(draw_error)?;
            }
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .label_font(text(14, BLACK))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(draw_error)?;
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::benchmark::{settings, Setting};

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
        let chart = line_chart(
            "loss",
            "step",
            "loss",
            true,
            &[Series {
                label: "loss",
                colour: [0.1, 0.4, 0.7],
                points: vec![(0.0, 1.0), (10.0, 0.1), (20.0, 0.05)],
            }],
        )
        .unwrap();
        assert_eq!(chart.dims(), (PANEL_W as usize, PANEL_H as usize, 3));
    }
}
