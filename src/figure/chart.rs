//! Line charts on white RGB bitmaps, drawn with plotters in the embedded font: the training
//! curves, and the axis helpers the `bench` plot shares.
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::figure::{draw_error, rgb, text, to_image, FigureError};
use crate::image::FloatImage;

/// The size of one chart panel, px.
pub const PANEL_W: u32 = 640;
pub const PANEL_H: u32 = 480;

/// A colour as linear-light RGB in 0..=1.
pub type Rgb = [f32; 3];

/// Axis range of `v` padded by 5 %, at least `min_span` wide.
pub fn range(v: impl Iterator<Item = f64>, min_span: f64) -> (f64, f64) {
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

pub fn tick_label(v: f64) -> String {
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
pub fn bitmap(
    w: u32,
    h: u32,
    draw: impl FnOnce(&DrawingArea<BitMapBackend<'_>, Shift>) -> Result<(), FigureError>,
) -> Result<FloatImage, FigureError> {
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        draw(&root)?;
        root.present().map_err(draw_error)?;
    }
    Ok(to_image(w as usize, h as usize, &buf))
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
) -> Result<FloatImage, FigureError> {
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

    #[test]
    fn line_chart_has_its_size() {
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
