//! `evshutter doctor`: what a user runs first with hardware. Each check passes or says what to
//! do: the udev rule for USB access, the cameras found (model, serial, firmware), the Aravis
//! library, and — with both cameras open — the strobe wire checked live (start edges counted on
//! every trigger-in channel while the frame camera runs) and the drift between the two clocks.
//!
//! - [`checks`]: the static checks (udev rule, cameras, Aravis);
//! - [`live`]: the strobe and clock checks on running cameras.
pub mod checks;
pub mod live;

use std::fmt;
use std::path::PathBuf;

use evshutter_rig::device::FrameCamera;
use evshutter_rig::prophesee::{self, UsbBackend};

use crate::acquire::rigfile::{FrameCameraSpec, RigDescription};
pub use live::LiveOptions;

/// Opens the rig's frame camera; the error says what to do.
pub type FrameOpener<'a> = dyn Fn(&FrameCameraSpec) -> Result<Box<dyn FrameCamera>, String> + 'a;

/// Where the doctor looks.
pub struct Environment<'a> {
    /// udev rule directories ([`checks::system_rule_dirs`]).
    pub udev_dirs: Vec<PathBuf>,
    /// The USB the event camera is on (a real bus, or an emulated camera).
    pub usb: &'a dyn UsbBackend,
    /// The Aravis library version, where this build has Aravis.
    pub aravis: Option<(u32, u32, u32)>,
    /// Opens the rig's frame camera (the capture's own opener); errors say what to do.
    pub open_frames: &'a FrameOpener<'a>,
}

/// Every check, for `rig` (without one: the udev rule, Aravis and the event cameras on USB).
pub fn run(env: &Environment<'_>, rig: Option<&RigDescription>, live: &LiveOptions) -> Report {
    let mut report = Report::default();
    report.checks.push(checks::udev_rule(&env.udev_dirs));
    report.checks.push(checks::aravis(env.aravis));
    let Some(rig) = rig else {
        report
            .checks
            .push(match prophesee::list_cameras(env.usb, true) {
                Ok(list) if list.cameras.is_empty() => Check::new(
                    "event camera",
                    Status::Fail,
                    "no Prophesee camera on USB: check the cable (USB 3) and `evshutter devices`",
                ),
                Ok(list) => Check::new(
                    "event camera",
                    Status::Pass,
                    format!(
                        "{} Prophesee camera(s) on USB; give --rig RIG.toml to check the rig",
                        list.cameras.len()
                    ),
                ),
                Err(e) => Check::new(
                    "event camera",
                    Status::Fail,
                    format!("listing USB devices: {e}"),
                ),
            });
        return report;
    };
    // Trigger-in off at open: the live check switches every channel on itself.
    let options = crate::acquire::devices::evk4_options(&rig.event_camera, None);
    let event_cam = prophesee::open_camera(env.usb, rig.event_camera.serial.as_deref(), options);
    let mut event_cam = match event_cam {
        Ok(c) => {
            let firmware = c
                .identity()
                .release_version
                .map(|v| format!("{}.{}.{}", v >> 16, (v >> 8) & 0xFF, v & 0xFF));
            report
                .checks
                .push(checks::event_camera(&c, firmware.as_deref()));
            Some(c)
        }
        Err(e) => {
            report
                .checks
                .push(checks::not_opened("event camera", &format!("{e}")));
            None
        }
    };
    let mut frame_cam = match (env.open_frames)(&rig.frame_camera) {
        Ok(c) => {
            report.checks.push(checks::frame_camera(&*c));
            Some(c)
        }
        Err(e) => {
            report.checks.push(checks::not_opened("frame camera", &e));
            None
        }
    };
    match (&mut event_cam, &mut frame_cam) {
        (Some(e), Some(f)) => report
            .checks
            .extend(live::strobe_and_clock(e, &mut **f, rig, live)),
        _ => report.checks.push(Check::new(
            "strobe",
            Status::Skip,
            "needs both cameras open (see above)",
        )),
    }
    report
}

/// How a check came out.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    Pass,
    /// Works, with something to know (e.g. an older library with a workaround in force).
    Warn,
    Fail,
    /// Not applicable here (no strobe wire in the rig, no frame camera).
    Skip,
}

impl fmt::Display for Status {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Pass => "ok",
            Self::Warn => "warn",
            Self::Fail => "FAIL",
            Self::Skip => "skip",
        })
    }
}

/// One check's outcome: what was found, or what to do.
#[derive(Clone, Debug, PartialEq)]
pub struct Check {
    pub name: &'static str,
    pub status: Status,
    pub detail: String,
}

impl Check {
    pub fn new(name: &'static str, status: Status, detail: impl Into<String>) -> Self {
        Self {
            name,
            status,
            detail: detail.into(),
        }
    }
}

/// All checks of a run.
#[derive(Clone, Debug, Default)]
pub struct Report {
    pub checks: Vec<Check>,
}

impl Report {
    /// No check failed.
    pub fn passed(&self) -> bool {
        self.checks.iter().all(|c| c.status != Status::Fail)
    }

    pub fn get(&self, name: &str) -> Option<&Check> {
        self.checks.iter().find(|c| c.name == name)
    }

    pub fn to_text(&self) -> String {
        self.checks
            .iter()
            .map(|c| format!("[{:>4}] {:<14} {}\n", c.status, c.name, c.detail))
            .collect()
    }
}
