//! The run-time-against-error plot of `evshutter bench`, drawn into an RGB image: one panel per
//! event sensor, run time (ms, log scale) across, PSNR (dB) up, one colour per method; the
//! default setting of each method is a filled disc, the other settings hollow squares.
//! Drawn with our own bitmap font, so it needs no system fonts or plotting crate.
use super::font::{glyph, GLYPH_H, GLYPH_W};
use super::{BenchSummary, Events};
use crate::correct::Method;
use crate::image::FloatImage;

const PANEL_W: usize = 560;
const PANEL_H: usize = 420;
const MARGIN_L: usize = 70;
const MARGIN_R: usize = 20;
const MARGIN_T: usize = 40;
const MARGIN_B: usize = 60;
const LEGEND_H: usize = 64;
/// Font pixels are drawn 2×2.
const SCALE: usize = 2;

pub type Rgb = [f32; 3];
const BLACK: Rgb = [0.0; 3];
const GRID: Rgb = [0.85; 3];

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

/// A white canvas with pixel, line, text and marker drawing (values are display codes).
struct Canvas {
    img: FloatImage,
}

impl Canvas {
    fn new(w: usize, h: usize) -> Self {
        Self {
            img: FloatImage::filled(w, h, 3, 1.0).expect("plot size is valid"),
        }
    }

    fn set(&mut self, x: i64, y: i64, c: Rgb) {
        let (w, h, _) = self.img.dims();
        if x >= 0 && y >= 0 && (x as usize) < w && (y as usize) < h {
            self.img
                .pixel_mut(x as usize, y as usize)
                .copy_from_slice(&c);
        }
    }

    fn rect(&mut self, x0: i64, y0: i64, x1: i64, y1: i64, c: Rgb) {
        for y in y0..=y1 {
            for x in x0..=x1 {
                self.set(x, y, c);
            }
        }
    }

    fn hline(&mut self, x0: i64, x1: i64, y: i64, c: Rgb) {
        self.rect(x0, y, x1, y, c);
    }

    fn vline(&mut self, x: i64, y0: i64, y1: i64, c: Rgb) {
        self.rect(x, y0, x, y1, c);
    }

    fn text_width(s: &str) -> i64 {
        (s.chars().count() * (GLYPH_W + 1) * SCALE) as i64
    }

    /// `s` with its top-left corner at (x, y).
    fn text(&mut self, x: i64, y: i64, s: &str, c: Rgb) {
        for (i, ch) in s.chars().enumerate() {
            let rows = glyph(ch);
            let gx = x + (i * (GLYPH_W + 1) * SCALE) as i64;
            for (r, bits) in rows.iter().enumerate() {
                for col in 0..GLYPH_W {
                    if bits >> (GLYPH_W - 1 - col) & 1 == 1 {
                        let px = gx + (col * SCALE) as i64;
                        let py = y + (r * SCALE) as i64;
                        self.rect(px, py, px + SCALE as i64 - 1, py + SCALE as i64 - 1, c);
                    }
                }
            }
        }
    }

    fn disc(&mut self, x: i64, y: i64, r: i64, c: Rgb) {
        for dy in -r..=r {
            for dx in -r..=r {
                if dx * dx + dy * dy <= r * r + r {
                    self.set(x + dx, y + dy, c);
                }
            }
        }
    }

    fn square(&mut self, x: i64, y: i64, r: i64, c: Rgb) {
        for t in 0..2 {
            let r = r - t;
            self.hline(x - r, x + r, y - r, c);
            self.hline(x - r, x + r, y + r, c);
            self.vline(x - r, y - r, y + r, c);
            self.vline(x + r, y - r, y + r, c);
        }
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
    if v >= 1.0 {
        format!("{v:.0}")
    } else {
        let s = format!("{v:.3}");
        s.trim_end_matches('0').to_string()
    }
}

/// Draws one panel with its top-left corner at (ox, 0).
fn panel(c: &mut Canvas, ox: i64, title: &str, points: &[&BenchSummary]) {
    let (x0, y0) = (ox + MARGIN_L as i64, MARGIN_T as i64);
    let (x1, y1) = (
        ox + (PANEL_W - MARGIN_R) as i64,
        (PANEL_H - MARGIN_B) as i64,
    );
    let (lx0, lx1) = range(points.iter().map(|p| p.runtime_ms.max(1e-3).log10()), 1.0);
    let (py0, py1) = range(points.iter().map(|p| p.psnr_db), 4.0);
    let sx = |v: f64| x0 + ((v - lx0) / (lx1 - lx0) * (x1 - x0) as f64).round() as i64;
    let sy = |v: f64| y1 - ((v - py0) / (py1 - py0) * (y1 - y0) as f64).round() as i64;
    // Grid and ticks: decades (and 2×, 5×) across, round dB steps up.
    let mut decade = lx0.floor() as i32;
    while f64::from(decade) <= lx1 {
        let steps: &[f64] = if lx1 - lx0 > 3.0 {
            &[1.0]
        } else {
            &[1.0, 2.0, 5.0]
        };
        for &m in steps {
            let v = m * 10f64.powi(decade);
            let lv = v.log10();
            if lv < lx0 || lv > lx1 {
                continue;
            }
            let x = sx(lv);
            c.vline(x, y0, y1, GRID);
            let label = tick_label(v);
            c.text(x - Canvas::text_width(&label) / 2, y1 + 8, &label, BLACK);
        }
        decade += 1;
    }
    let step = [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .find(|s| (py1 - py0) / s <= 8.0)
        .unwrap_or(20.0);
    let mut v = (py0 / step).ceil() * step;
    while v <= py1 {
        let y = sy(v);
        c.hline(x0, x1, y, GRID);
        let label = format!("{v:.0}");
        c.text(
            x0 - 8 - Canvas::text_width(&label),
            y - (GLYPH_H * SCALE / 2) as i64,
            &label,
            BLACK,
        );
        v += step;
    }
    c.hline(x0, x1, y1, BLACK);
    c.vline(x0, y0, y1, BLACK);
    c.text(
        ox + PANEL_W as i64 / 2 - Canvas::text_width(title) / 2,
        4,
        title,
        BLACK,
    );
    let xlabel = "RUNTIME MS PER IMAGE (LOG)";
    c.text(
        (x0 + x1) / 2 - Canvas::text_width(xlabel) / 2,
        y1 + 32,
        xlabel,
        BLACK,
    );
    c.text(ox + 6, y0 - 18, "PSNR DB", BLACK);
    // Hollow squares first, so the defaults are drawn on top.
    for p in points.iter().filter(|p| p.label != "default") {
        let col = colour(p.setting.method);
        c.square(sx(p.runtime_ms.max(1e-3).log10()), sy(p.psnr_db), 5, col);
    }
    for p in points.iter().filter(|p| p.label == "default") {
        let col = colour(p.setting.method);
        c.disc(sx(p.runtime_ms.max(1e-3).log10()), sy(p.psnr_db), 6, col);
    }
}

/// The plot of `summary`: one panel per event sensor present (noisy first).
pub fn runtime_psnr(summary: &[BenchSummary]) -> FloatImage {
    let sensors: Vec<Events> = [Events::Noisy, Events::Clean]
        .into_iter()
        .filter(|e| summary.iter().any(|s| s.events == *e))
        .collect();
    let panels = sensors.len().max(1);
    let mut c = Canvas::new(PANEL_W * panels, PANEL_H + LEGEND_H);
    for (i, e) in sensors.iter().enumerate() {
        let points: Vec<&BenchSummary> = summary.iter().filter(|s| s.events == *e).collect();
        let title = format!("{} EVENTS, MEAN OVER SCENES", e.name());
        panel(&mut c, (i * PANEL_W) as i64, &title, &points);
    }
    // Legend entries left to right, wrapping to a second line on a narrow (one-panel) plot.
    let width = (PANEL_W * panels) as i64;
    let (mut x, mut y) = (MARGIN_L as i64, (PANEL_H + 8) as i64);
    let entries: Vec<(String, Option<Rgb>)> = Method::ALL
        .into_iter()
        .map(|m| (m.name().to_uppercase(), Some(colour(m))))
        .chain([
            ("DEFAULT".to_string(), Some(BLACK)),
            ("OTHER SETTINGS (C, TILE, SKIP)".to_string(), None),
        ])
        .collect();
    for (label, disc) in entries {
        let w = 18 + Canvas::text_width(&label) + 24;
        if x + w > width {
            x = MARGIN_L as i64;
            y += 24;
        }
        match disc {
            Some(col) => c.disc(x + 6, y + 7, 6, col),
            None => c.square(x + 6, y + 7, 5, BLACK),
        }
        c.text(x + 18, y, &label, BLACK);
        x += w;
    }
    c.img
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
) -> FloatImage {
    let mut c = Canvas::new(PANEL_W, PANEL_H + LEGEND_H);
    let ty = |v: f64| if log_y { v.max(1e-9).log10() } else { v };
    let all = || series.iter().flat_map(|s| s.points.iter());
    let (lx0, lx1) = range(all().map(|p| p.0), 1.0);
    let (ly0, ly1) = range(all().map(|p| ty(p.1)), if log_y { 0.3 } else { 1.0 });
    let (x0, y0) = (MARGIN_L as i64, MARGIN_T as i64);
    let (x1, y1) = ((PANEL_W - MARGIN_R) as i64, (PANEL_H - MARGIN_B) as i64);
    let sx = |v: f64| x0 + ((v - lx0) / (lx1 - lx0) * (x1 - x0) as f64).round() as i64;
    let sy = |v: f64| y1 - ((ty(v) - ly0) / (ly1 - ly0) * (y1 - y0) as f64).round() as i64;
    for k in 0..=4 {
        let v = ly0 + (ly1 - ly0) * k as f64 / 4.0;
        let y = y1 - ((v - ly0) / (ly1 - ly0) * (y1 - y0) as f64).round() as i64;
        c.hline(x0, x1, y, GRID);
        let shown = if log_y { 10f64.powf(v) } else { v };
        let label = if shown.abs() >= 10.0 {
            format!("{shown:.1}")
        } else {
            format!("{shown:.3}")
        };
        c.text(
            x0 - 8 - Canvas::text_width(&label),
            y - (GLYPH_H * SCALE / 2) as i64,
            &label,
            BLACK,
        );
    }
    for k in 0..=4 {
        let v = lx0 + (lx1 - lx0) * k as f64 / 4.0;
        let x = sx(v);
        c.vline(x, y0, y1, GRID);
        let label = format!("{:.0}", v.max(0.0));
        c.text(x - Canvas::text_width(&label) / 2, y1 + 8, &label, BLACK);
    }
    c.hline(x0, x1, y1, BLACK);
    c.vline(x0, y0, y1, BLACK);
    c.text(
        PANEL_W as i64 / 2 - Canvas::text_width(title) / 2,
        4,
        title,
        BLACK,
    );
    c.text(
        (x0 + x1) / 2 - Canvas::text_width(x_label) / 2,
        y1 + 32,
        x_label,
        BLACK,
    );
    c.text(6, y0 - 18, y_label, BLACK);
    for s in series {
        let mut prev: Option<(i64, i64)> = None;
        for &(x, y) in &s.points {
            if !(x.is_finite() && y.is_finite()) {
                continue;
            }
            let p = (sx(x), sy(y));
            if let Some(q) = prev {
                let n = (p.0 - q.0).abs().max((p.1 - q.1).abs()).max(1);
                for i in 0..=n {
                    let xi = q.0 + (p.0 - q.0) * i / n;
                    let yi = q.1 + (p.1 - q.1) * i / n;
                    c.rect(xi, yi, xi + 1, yi + 1, s.colour);
                }
            }
            if s.points.len() < 40 {
                c.disc(p.0, p.1, 3, s.colour);
            }
            prev = Some(p);
        }
    }
    let (mut x, mut y) = (MARGIN_L as i64, (PANEL_H + 8) as i64);
    for s in series {
        let label = s.label.to_uppercase();
        let w = 18 + Canvas::text_width(&label) + 24;
        if x + w > PANEL_W as i64 {
            x = MARGIN_L as i64;
            y += 24;
        }
        c.disc(x + 6, y + 7, 6, s.colour);
        c.text(x + 18, y, &label, BLACK);
        x += w;
    }
    c.img
}
