//! `evshutter doctor [--rig RIG.toml]`: what to run first with hardware; every check passes or
//! says what to do. Exits non-zero when a check fails.
use std::path::PathBuf;

use anyhow::{bail, Result};
use clap::Args;
use evshutter::acquire::doctor::{self, checks, Environment, LiveOptions};
use evshutter::acquire::rigfile::RigDescription;
use evshutter::rig::prophesee::{self, UsbBackend};

#[derive(Args)]
pub struct DoctorArgs {
    /// The rig description: its cameras are opened and the strobe wire checked live.
    #[arg(long)]
    rig: Option<PathBuf>,
    /// Frames to take for the strobe and clock checks.
    #[arg(long, default_value_t = 100)]
    frames: usize,
    /// The event camera is an emulated EVK4 streaming this EVT 3.0 file (a dry run of the
    /// checks without hardware).
    #[arg(long, value_name = "FILE")]
    emulated: Option<PathBuf>,
}

pub fn run(args: DoctorArgs) -> Result<()> {
    let rig = args.rig.as_deref().map(RigDescription::load).transpose()?;
    let usb: Box<dyn UsbBackend> = match &args.emulated {
        Some(file) => Box::new(evshutter_mock_camera(file)?),
        None => prophesee::default_backend(),
    };
    let open_frames = |spec: &evshutter::acquire::rigfile::FrameCameraSpec| {
        evshutter::acquire::devices::open_frame_camera(spec)
            .map_err(|e| evshutter::acquire::errors::chain(&e))
    };
    let env = Environment {
        udev_dirs: checks::system_rule_dirs(),
        usb: &*usb,
        aravis: aravis_version(),
        open_frames: &open_frames,
    };
    let live = LiveOptions {
        frames: args.frames,
        ..LiveOptions::default()
    };
    let report = doctor::run(&env, rig.as_ref(), &live);
    out!("{}", report.to_text());
    if !report.passed() {
        bail!("some checks failed (see above)");
    }
    Ok(())
}

fn evshutter_mock_camera(
    file: &std::path::Path,
) -> Result<evshutter::mock::prophesee::EmulatedCamera> {
    use evshutter::mock::prophesee::{EmulatedCamera, EmulatedConfig, EmulatedPacing};
    let config = EmulatedConfig {
        pacing: EmulatedPacing::Recorded { speed: 1.0 },
        ..EmulatedConfig::default()
    };
    Ok(EmulatedCamera::from_file(file, None, config)?)
}

#[cfg(feature = "aravis")]
fn aravis_version() -> Option<(u32, u32, u32)> {
    let v = evshutter::rig::aravis::runtime_version();
    Some((v.major, v.minor, v.micro))
}

#[cfg(not(feature = "aravis"))]
fn aravis_version() -> Option<(u32, u32, u32)> {
    None
}
