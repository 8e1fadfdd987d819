//! `evshutter calibrate SEQ`: event↔frame homography and clock offset of a recorded sequence.
use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::Args;
use evshutter::acquire::calibrate::overlay::render_overlay;
use evshutter::acquire::calibrate::{calibrate_sequence, CalibrateOptions, CALIBRATION_FILE};
use evshutter::calibration::BoardSpec;
use evshutter::image::io::from_rig_image;
use evshutter::image::Transfer;
use evshutter::rig::events::EventBuffer;
use evshutter::rig::sequence::{update_manifest, SequenceReader};

#[derive(Args)]
pub struct CalibrateArgs {
    /// The sequence folder (frames of a chessboard, events of it blinking or moving).
    seq: PathBuf,
    /// Inner corners of the board, COLSxROWS.
    #[arg(long, default_value = "9x6")]
    board: String,
    /// Side of one square, e.g. `25mm` (millimetres when no unit is given).
    #[arg(long, default_value = "25mm")]
    square: String,
    /// Frames to examine at most (spread over the sequence).
    #[arg(long, default_value_t = 40)]
    max_views: usize,
    /// Events accumulated per frame for its event image, µs, centred on the mid-exposure.
    #[arg(long, default_value_t = 20_000)]
    event_window_us: i64,
    /// Where to write the overlay PNG (default: SEQ/calibration/overlay.png).
    #[arg(long)]
    overlay: Option<PathBuf>,
    /// Refine the frame's corners on the encoded image only, not again on linear light (for
    /// frames whose stored transfer curve is not what the camera applied).
    #[arg(long)]
    refine_encoded: bool,
    /// The frame camera's intrinsics and distortion from `evshutter calibrate-camera`: stored
    /// with the result, and the homography's fit on undistorted frame corners is reported.
    #[arg(long, value_name = "camera.toml")]
    camera: Option<PathBuf>,
    /// Print the result without writing calibration.toml or changing the manifest.
    #[arg(long)]
    dry_run: bool,
}

pub(crate) fn parse_board(s: &str) -> Result<(usize, usize)> {
    let (c, r) = s
        .split_once(['x', 'X'])
        .with_context(|| format!("--board {s:?}: expected COLSxROWS, e.g. 9x6"))?;
    let parse = |v: &str| {
        v.trim()
            .parse::<usize>()
            .with_context(|| format!("--board {s:?}: {v:?} is not a corner count"))
    };
    Ok((parse(c)?, parse(r)?))
}

pub(crate) fn parse_square_mm(s: &str) -> Result<f64> {
    let t = s.trim();
    let (num, scale) = if let Some(v) = t.strip_suffix("mm") {
        (v, 1.0)
    } else if let Some(v) = t.strip_suffix("cm") {
        (v, 10.0)
    } else if let Some(v) = t.strip_suffix('m') {
        (v, 1000.0)
    } else {
        (t, 1.0)
    };
    let v: f64 = num
        .trim()
        .parse()
        .with_context(|| format!("--square {s:?}: expected a length such as 25mm"))?;
    if !(v.is_finite() && v > 0.0) {
        bail!("--square {s:?}: must be a positive length");
    }
    Ok(v * scale)
}

pub fn run(args: CalibrateArgs) -> Result<()> {
    let (cols, rows) = parse_board(&args.board)?;
    let options = CalibrateOptions {
        board: BoardSpec::new(cols, rows, parse_square_mm(&args.square)?)?,
        max_views: args.max_views,
        event_window_us: args.event_window_us,
        refine_frame_in_linear_light: !args.refine_encoded,
        frame_camera: args
            .camera
            .as_deref()
            .map(evshutter::acquire::calibrate::CameraFile::load)
            .transpose()?,
        ..CalibrateOptions::default()
    };
    let report = calibrate_sequence(&args.seq, &options)?;
    let found_frame = report.views.iter().filter(|v| v.in_frame.is_ok()).count();
    let found_events = report.views.iter().filter(|v| v.in_events.is_ok()).count();
    outln!(
        "views examined: {}  board in frames: {found_frame}  in event images: {found_events}",
        report.views.len()
    );
    for v in &report.views {
        let f = match &v.in_frame {
            Ok(d) => format!("frame ok ({:.3} px local rms)", d.local_fit.rms),
            Err(e) => format!("frame: {e}"),
        };
        let e = match &v.in_events {
            Ok(d) => format!("events ok ({:.3} px local rms)", d.local_fit.rms),
            Err(e) => format!("events: {e}"),
        };
        outln!("  frame {:>5}: {f}; {e}", v.frame);
    }
    match (&report.homography, &report.homography_error) {
        (Some(h), _) => {
            let m = h.homography.matrix();
            let s = m[(2, 2)];
            outln!(
                "event → frame homography ({} inlier corners of {}): rms {:.3} px, max {:.3} px",
                h.num_inliers(),
                h.inliers.len(),
                h.inlier_residuals.rms,
                h.inlier_residuals.max
            );
            for r in 0..3 {
                outln!(
                    "  [{:>12.6} {:>12.6} {:>12.4}]",
                    m[(r, 0)] / s,
                    m[(r, 1)] / s,
                    m[(r, 2)] / s
                );
            }
        }
        (None, Some(e)) => outln!("event → frame homography: not found: {e}"),
        (None, None) => {}
    }
    if let Some(u) = &report.undistorted_homography {
        outln!(
            "  on undistorted frame corners (--camera): rms {:.3} px, max {:.3} px",
            u.inlier_residuals.rms,
            u.inlier_residuals.max
        );
    }
    match (&report.time, &report.time_error) {
        (Some(t), _) => outln!(
            "clock ({}): event time = frame time {:+.3} µs at frame time {} µs, drift {:+.3} ppm, residual {:.3} µs over {} samples",
            t.method, t.offset_us, t.reference_us, t.drift_ppm, t.residual_rms_us, t.samples
        ),
        (None, Some(e)) => outln!("clock: not calibrated: {e}"),
        (None, None) => {}
    }
    if report.homography.is_none() && report.time.is_none() {
        bail!("nothing could be calibrated in {}", args.seq.display());
    }
    if args.dry_run {
        return Ok(());
    }
    let path = args.seq.join(CALIBRATION_FILE);
    report.file.save(&path)?;
    update_manifest(&args.seq, |m| {
        m.calibration
            .insert("file".into(), CALIBRATION_FILE.to_string().into());
    })?;
    outln!("wrote {}", path.display());

    // The overlay: the first view seen by both sensors (else the first view).
    let seq = SequenceReader::open(&args.seq)?;
    let view = report
        .views
        .iter()
        .find(|v| v.in_frame.is_ok() && v.in_events.is_ok())
        .or(report.views.first());
    if let Some(view) = view {
        let transfer = seq
            .manifest()
            .frame_sensor
            .as_ref()
            .and_then(|f| f.transfer.as_deref())
            .map(|t| t.parse::<Transfer>())
            .transpose()
            .map_err(anyhow::Error::msg)?
            .unwrap_or(Transfer::Srgb);
        let frame = from_rig_image(&seq.read_frame(view.frame)?, transfer)
            .map_err(anyhow::Error::msg)?
            .luminance();
        let mut events = EventBuffer::default();
        let mut triggers = Vec::new();
        if let Some(mid) = seq.frames()[view.frame].mid_exposure_us() {
            let half = args.event_window_us / 2;
            seq.read_window(mid - half, mid + half, &mut events, &mut triggers)?;
        }
        let overlay = args
            .overlay
            .clone()
            .unwrap_or_else(|| args.seq.join("calibration/overlay.png"));
        let frame_corners = view
            .in_frame
            .as_ref()
            .map(|d| d.corners.clone())
            .unwrap_or_default();
        let event_corners = view
            .in_events
            .as_ref()
            .map(|d| d.corners.clone())
            .unwrap_or_default();
        let drawn = render_overlay(
            &frame,
            transfer,
            events.as_slice(),
            report.file.event_to_frame.as_ref(),
            &frame_corners,
            &event_corners,
        );
        evshutter::image::io::save_png(&overlay, &drawn, 8, Transfer::Srgb)?;
        outln!(
            "wrote {} (events over frame {})",
            overlay.display(),
            view.frame
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn board_and_square_parse() {
        assert_eq!(parse_board("9x6").unwrap(), (9, 6));
        assert!(parse_board("9-6")
            .unwrap_err()
            .to_string()
            .contains("COLSxROWS"));
        assert_eq!(parse_square_mm("25mm").unwrap(), 25.0);
        assert_eq!(parse_square_mm("2.5cm").unwrap(), 25.0);
        assert_eq!(parse_square_mm("0.025m").unwrap(), 25.0);
        assert!(parse_square_mm("-3mm").is_err());
    }
}
