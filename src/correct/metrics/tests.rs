//! Golden values from scikit-image 0.26.0 (rust-stack.md §4) on A[i,j] = (i+j)/110 and
//! B = clip(A + 0.1·sin(0.7j)·cos(0.3i), 0, 1), 64 rows × 48 columns.
use super::*;

fn planes(rows: usize, cols: usize) -> (Vec<f64>, Vec<f64>) {
    let mut a = Vec::new();
    let mut b = Vec::new();
    for i in 0..rows {
        for j in 0..cols {
            let v = (i + j) as f64 / 110.0;
            a.push(v);
            b.push((v + 0.1 * (0.7 * j as f64).sin() * (0.3 * i as f64).cos()).clamp(0.0, 1.0));
        }
    }
    (a, b)
}

fn images(rows: usize, cols: usize, channels: usize) -> (FloatImage, FloatImage) {
    let (a, b) = planes(rows, cols);
    let rep = |p: Vec<f64>| {
        p.into_iter()
            .flat_map(|v| std::iter::repeat_n(v as f32, channels))
            .collect::<Vec<f32>>()
    };
    (
        FloatImage::from_vec(cols, rows, channels, rep(a)).unwrap(),
        FloatImage::from_vec(cols, rows, channels, rep(b)).unwrap(),
    )
}

#[test]
fn ssim_matches_skimage_on_f64_planes() {
    let (a, b) = planes(64, 48);
    let g = ssim_plane(&a, &b, 48, 64, 1.0, SsimWindow::GAUSSIAN).unwrap();
    let u = ssim_plane(&a, &b, 48, 64, 1.0, SsimWindow::Uniform7).unwrap();
    assert!((g - 0.4770818524).abs() < 1e-9, "gaussian {g}");
    assert!((u - 0.4737907700).abs() < 1e-9, "uniform {u}");
    // The transposed arrays give the other published values: rows and columns are not mixed up.
    let (a, b) = planes(48, 64);
    let g = ssim_plane(&a, &b, 64, 48, 1.0, SsimWindow::GAUSSIAN).unwrap();
    let u = ssim_plane(&a, &b, 64, 48, 1.0, SsimWindow::Uniform7).unwrap();
    assert!((g - 0.4722369248).abs() < 1e-9, "gaussian transposed {g}");
    assert!((u - 0.4651483483).abs() < 1e-9, "uniform transposed {u}");
}

#[test]
fn image_metrics_match_skimage_within_f32_rounding() {
    for channels in [1, 3] {
        let (a, b) = images(64, 48, channels);
        let p = psnr(&a, &b, 1.0).unwrap();
        assert!((p - 25.9890287971).abs() < 1e-5, "psnr {p}");
        let g = ssim(&a, &b, 1.0, SsimWindow::GAUSSIAN).unwrap();
        assert!((g - 0.4770818524).abs() < 1e-6, "ssim {g}");
        let u = ssim(&a, &b, 1.0, SsimWindow::Uniform7).unwrap();
        assert!((u - 0.4737907700).abs() < 1e-6, "ssim7 {u}");
    }
    let (a, b) = images(48, 64, 1);
    assert!((psnr(&a, &b, 1.0).unwrap() - 26.0961815701).abs() < 1e-5);
}

#[test]
fn identical_images_are_perfect_and_bad_pairs_are_errors() {
    let (a, b) = images(64, 48, 3);
    assert_eq!(psnr(&a, &a, 1.0).unwrap(), f64::INFINITY);
    assert!((ssim(&a, &a, 1.0, SsimWindow::GAUSSIAN).unwrap() - 1.0).abs() < 1e-12);
    let (small, _) = images(10, 48, 3);
    assert!(matches!(
        psnr(&a, &small, 1.0),
        Err(MetricError::Size { .. })
    ));
    assert!(matches!(
        ssim(&small, &small, 1.0, SsimWindow::GAUSSIAN),
        Err(MetricError::TooSmall { window: 11, .. })
    ));
    let mut nan = b.clone();
    nan.pixel_mut(3, 2)[1] = f32::NAN;
    let e = psnr(&a, &nan, 1.0).unwrap_err();
    assert!(
        matches!(
            e,
            MetricError::NonFinite {
                which: "second",
                x: 3,
                y: 2,
                c: 1,
                ..
            }
        ),
        "{e}"
    );
    assert!(matches!(psnr(&a, &b, 0.0), Err(MetricError::DataRange(_))));
}

#[test]
fn evaluation_means_per_image_scores() {
    let (a, b) = images(64, 48, 3);
    let mut ev = Evaluation::default();
    assert_eq!(ev.mean_psnr_db(), None);
    ev.push(ImageScores::compute("ab", &a, &b, 1.0).unwrap());
    let shifted = a.map(|v| (v + 0.01).min(1.0));
    let second = ImageScores::compute("shift", &shifted, &a, 1.0).unwrap();
    let expect = (ev.images[0].psnr_db + second.psnr_db) / 2.0;
    ev.push(second);
    assert!((ev.mean_psnr_db().unwrap() - expect).abs() < 1e-12);
    assert!((ev.images[0].ssim - 0.4770818524).abs() < 1e-6);
    assert!(ev.mean_ssim().unwrap() > ev.images[0].ssim);
}

#[test]
fn for_metrics_encodes_and_clamps() {
    let img = FloatImage::from_vec(3, 1, 1, vec![-0.5, 0.214_041, 4.0]).unwrap();
    let m = for_metrics(&img, Transfer::Srgb);
    assert_eq!(m.data()[0], 0.0);
    assert!((m.data()[1] - 0.5).abs() < 1e-5);
    assert_eq!(m.data()[2], 1.0);
}
