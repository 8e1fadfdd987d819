//! The training record: `curve.csv` (one row per logged step: loss terms, learning rate,
//! validation scores where measured) and `curve.png` (loss and validation PSNR against step,
//! with the validation set's `none` and best model-free means as reference lines).
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::Path;

use crate::correct::model::ModelError;
use crate::figure::chart::{line_chart, Series};
use crate::image::{io::save_png, FloatImage, Transfer};

pub const HEADER: &str =
    "step,loss,image,gradient,warp,lr,grad_norm,elapsed_s,val_psnr_db,val_ssim,val_worst_gain_db";

#[derive(Clone, Debug, Default, PartialEq)]
pub struct Row {
    pub step: u64,
    pub loss: f64,
    pub image: f64,
    pub gradient: f64,
    pub warp: f64,
    pub lr: f64,
    pub grad_norm: f64,
    pub elapsed_s: f64,
    pub val: Option<(f64, f64, f64)>,
}

impl Row {
    fn csv(&self) -> String {
        let mut s = format!(
            "{},{:.6},{:.6},{:.6},{:.6},{:.3e},{:.4},{:.1}",
            self.step,
            self.loss,
            self.image,
            self.gradient,
            self.warp,
            self.lr,
            self.grad_norm,
            self.elapsed_s
        );
        match self.val {
            Some((p, q, w)) => {
                let _ = write!(s, ",{p:.3},{q:.4},{w:.3}");
            }
            None => s.push_str(",,,"),
        }
        s
    }

    fn parse(line: &str) -> Option<Row> {
        let f: Vec<&str> = line.split(',').collect();
        if f.len() != 11 {
            return None;
        }
        let num = |i: usize| f[i].parse::<f64>().ok();
        Some(Row {
            step: f[0].parse().ok()?,
            loss: num(1)?,
            image: num(2)?,
            gradient: num(3)?,
            warp: num(4)?,
            lr: num(5)?,
            grad_norm: num(6)?,
            elapsed_s: num(7)?,
            val: match (num(8), num(9), num(10)) {
                (Some(a), Some(b), Some(c)) => Some((a, b, c)),
                _ => None,
            },
        })
    }
}

/// Rows of an existing curve (a missing file is empty).
pub fn read(path: &Path) -> Vec<Row> {
    std::fs::read_to_string(path)
        .map(|s| s.lines().skip(1).filter_map(Row::parse).collect())
        .unwrap_or_default()
}

/// Rewrites the curve with `rows` (after a resume drops rows past the checkpoint).
pub fn rewrite(path: &Path, rows: &[Row]) -> Result<(), ModelError> {
    let mut s = String::from(HEADER);
    s.push('\n');
    for r in rows {
        s.push_str(&r.csv());
        s.push('\n');
    }
    std::fs::write(path, s).map_err(|e| ModelError::io(path, e))
}

pub fn append(path: &Path, row: &Row) -> Result<(), ModelError> {
    let new = !path.exists();
    let mut f = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .map_err(|e| ModelError::io(path, e))?;
    let mut s = String::new();
    if new {
        s.push_str(HEADER);
        s.push('\n');
    }
    s.push_str(&row.csv());
    s.push('\n');
    f.write_all(s.as_bytes())
        .map_err(|e| ModelError::io(path, e))
}

/// The plot: training loss (log) and validation PSNR side by side.
pub fn plot(
    path: &Path,
    rows: &[Row],
    none_db: f64,
    best_model_free_db: f64,
) -> Result<(), ModelError> {
    // Smooth the loss over windows so the curve reads through batch noise.
    let mut loss = Vec::new();
    let window = (rows.len() / 100).max(20);
    for chunk in rows.chunks(window) {
        let mean = chunk.iter().map(|r| r.loss).sum::<f64>() / chunk.len() as f64;
        loss.push((chunk.last().map_or(0, |r| r.step) as f64, mean));
    }
    let left = line_chart(
        "training loss",
        "step",
        "loss",
        true,
        &[Series {
            label: "loss",
            colour: [0.12, 0.47, 0.71],
            points: loss,
        }],
    )
    .map_err(|e| ModelError::Training(e.to_string()))?;
    let val: Vec<(f64, f64)> = rows
        .iter()
        .filter_map(|r| r.val.map(|v| (r.step as f64, v.0)))
        .collect();
    let flat = |v: f64| -> Vec<(f64, f64)> {
        let a = val.first().map_or(0.0, |p| p.0);
        let b = val.last().map_or(1.0, |p| p.0).max(a + 1.0);
        vec![(a, v), (b, v)]
    };
    let right = line_chart(
        "validation PSNR",
        "step",
        "PSNR, dB",
        false,
        &[
            Series {
                label: "net",
                colour: [0.58, 0.40, 0.74],
                points: val.clone(),
            },
            Series {
                label: "none",
                colour: [0.45, 0.45, 0.45],
                points: flat(none_db),
            },
            Series {
                label: "best model-free",
                colour: [0.17, 0.63, 0.17],
                points: flat(best_model_free_db),
            },
        ],
    )
    .map_err(|e| ModelError::Training(e.to_string()))?;
    let (w, h, _) = left.dims();
    let both = FloatImage::from_fn(2 * w, h, 3, |x, y, px| {
        let src = if x < w {
            left.pixel(x, y)
        } else {
            right.pixel(x - w, y)
        };
        px.copy_from_slice(src);
    })
    .map_err(|e| ModelError::Input(e.to_string()))?;
    save_png(path, &both, 8, Transfer::Linear).map_err(|e| ModelError::Training(e.to_string()))
}
