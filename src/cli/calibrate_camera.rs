//! `evshutter calibrate-camera DIR`: a frame camera's intrinsics and lens distortion from a
//! folder of chessboard photos, written as `camera.toml` with an undistorted preview.
use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use evshutter::acquire::calibrate::photos::{calibrate_photos, undistorted};
use evshutter::acquire::calibrate::CameraFile;
use evshutter::calibration::{BoardSpec, DetectorOptions, GrayImage, SubpixelOptions};

use super::calibrate::{parse_board, parse_square_mm};

#[derive(Args)]
pub struct CalibrateCameraArgs {
    /// Folder of photos of the chessboard (PNG, JPEG, TIFF, BMP), all from one camera.
    dir: PathBuf,
    /// Inner corners of the board, COLSxROWS.
    #[arg(long, default_value = "9x6")]
    board: String,
    /// Side of one square, e.g. `25mm` (millimetres when no unit is given).
    #[arg(long, default_value = "25mm")]
    square: String,
    /// Hold fx = fy (square pixels; OpenCV's CALIB_FIX_ASPECT_RATIO).
    #[arg(long)]
    fix_aspect: bool,
    /// Corner refinement: `default` (pixel gradients, window adapted to the squares: the
    /// lowest reprojection error) or `opencv` (cornerSubPix's 23×23 interpolated window, as
    /// OpenCV's calibration sample: reproduces its results; README *Calibration*).
    #[arg(long, default_value = "default", value_parser = ["default", "opencv"])]
    corners: String,
    /// Where to write the result (default: DIR/camera.toml).
    #[arg(short, long)]
    output: Option<PathBuf>,
    /// The undistorted preview of the first used photo (default: beside the output,
    /// `camera_undistorted.png`).
    #[arg(long)]
    preview: Option<PathBuf>,
}

pub fn run(args: CalibrateCameraArgs) -> Result<()> {
    let (cols, rows) = parse_board(&args.board)?;
    let square_mm = parse_square_mm(&args.square)?;
    let board = BoardSpec::new(cols, rows, square_mm)?;
    let detector = DetectorOptions {
        subpixel: Some(if args.corners == "opencv" {
            SubpixelOptions::opencv_compatible()
        } else {
            SubpixelOptions::default()
        }),
        ..DetectorOptions::default()
    };
    let result = calibrate_photos(&args.dir, &board, args.fix_aspect, &detector)?;
    let used = result.views.iter().filter(|v| v.rms_px.is_some()).count();
    outln!(
        "views: {} images, board found in {used}",
        result.views.len()
    );
    for v in &result.views {
        let name = v.path.file_name().map_or_else(
            || v.path.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        );
        match (&v.board, v.rms_px) {
            (Ok(_), Some(rms)) => outln!("  {name}: used, rms {rms:.3} px"),
            (Ok(_), None) => outln!("  {name}: found, not used"),
            (Err(why), _) => outln!("  {name}: rejected: {why}"),
        }
    }
    let cal = &result.calibration;
    let (k, d) = (cal.camera.matrix, cal.camera.distortion);
    outln!(
        "fx {:.3}  fy {:.3}  cx {:.3}  cy {:.3}  (image {}x{})",
        k.fx,
        k.fy,
        k.cx,
        k.cy,
        result.image_size.0,
        result.image_size.1
    );
    outln!(
        "distortion k1 {:.5}  k2 {:.5}  p1 {:.5}  p2 {:.5}  k3 {:.5}",
        d.k1,
        d.k2,
        d.p1,
        d.p2,
        d.k3
    );
    if let Some(sd) = cal.std_dev {
        let (s, e) = (sd.matrix, sd.distortion);
        outln!(
            "one standard deviation: fx {:.3}  fy {:.3}  cx {:.3}  cy {:.3}  k1 {:.5}  k2 {:.5}  \
             p1 {:.5}  p2 {:.5}  k3 {:.5}",
            s.fx,
            s.fy,
            s.cx,
            s.cy,
            e.k1,
            e.k2,
            e.p1,
            e.p2,
            e.k3
        );
    }
    outln!(
        "reprojection rms {:.4} px over {} corners (max {:.3} px)",
        cal.rms_px,
        cal.residuals.per_point.len(),
        cal.residuals.max
    );
    let size = (result.image_size.0 as u32, result.image_size.1 as u32);
    let mut file = CameraFile::new(&cal.camera, size, cal.rms_px, used);
    file.board = format!("{cols}x{rows}");
    file.square_mm = square_mm;
    let output = args
        .output
        .clone()
        .unwrap_or_else(|| args.dir.join("camera.toml"));
    file.save(&output)?;
    outln!("wrote {}", output.display());

    let first = result
        .views
        .iter()
        .find(|v| v.rms_px.is_some())
        .expect("a calibration has used views");
    let img = GrayImage::load(&first.path)?;
    let pixels = undistorted(&img, &cal.camera);
    let preview = args.preview.clone().unwrap_or_else(|| {
        output
            .parent()
            .map_or_else(PathBuf::new, PathBuf::from)
            .join("camera_undistorted.png")
    });
    image::GrayImage::from_raw(size.0, size.1, pixels)
        .context("preview buffer")?
        .save_with_format(&preview, image::ImageFormat::Png)
        .with_context(|| format!("writing {}", preview.display()))?;
    outln!(
        "wrote {} ({} undistorted)",
        preview.display(),
        first.path.display()
    );
    Ok(())
}
