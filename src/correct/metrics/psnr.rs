//! Peak signal-to-noise ratio.
use super::{check_pair, MetricError};
use crate::image::FloatImage;

/// `10·log10(R² / MSE)` over all pixels and channels (skimage `peak_signal_noise_ratio`);
/// `+∞` for identical images.
pub fn psnr(a: &FloatImage, b: &FloatImage, data_range: f64) -> Result<f64, MetricError> {
    check_pair(a, b, data_range)?;
    let sum: f64 = a
        .data()
        .iter()
        .zip(b.data())
        .map(|(&x, &y)| {
            let d = x as f64 - y as f64;
            d * d
        })
        .sum();
    let mse = sum / a.data().len() as f64;
    Ok(10.0 * (data_range * data_range / mse).log10())
}
