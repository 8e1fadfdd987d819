//! The checks that need no running camera.
use std::path::PathBuf;

use evshutter_rig::device::{EventCamera, FrameCamera};

use super::{Check, Status};

/// Where udev reads rules from.
pub const UDEV_RULE_DIRS: &[&str] = &[
    "/etc/udev/rules.d",
    "/usr/lib/udev/rules.d",
    "/lib/udev/rules.d",
];

/// The USB vendor id of the EVK4 (Cypress FX3 board) as rules spell it.
const EVK4_VENDOR: &str = "04b4";

/// A udev rule granting access to the EVK4 (vendor 04b4) is installed in one of `dirs`.
pub fn udev_rule(dirs: &[PathBuf]) -> Check {
    let found = dirs.iter().find_map(|d| {
        let entries = std::fs::read_dir(d).ok()?;
        entries.filter_map(|e| e.ok()).map(|e| e.path()).find(|p| {
            p.extension().is_some_and(|e| e == "rules")
                && std::fs::read_to_string(p).is_ok_and(|t| {
                    t.lines().any(|l| {
                        !l.trim_start().starts_with('#')
                            && l.contains(&format!("idVendor}}==\"{EVK4_VENDOR}\""))
                    })
                })
        })
    });
    match found {
        Some(p) => Check::new("udev rule", Status::Pass, format!("{} grants EVK4 access", p.display())),
        None => Check::new(
            "udev rule",
            Status::Fail,
            format!(
                "no rule for the EVK4 (USB vendor {EVK4_VENDOR}) in {}: install it with `sudo install -m 644 \
                 scripts/udev/99-evshutter-prophesee.rules /etc/udev/rules.d/ && sudo udevadm control \
                 --reload-rules && sudo udevadm trigger`, then replug the camera",
                dirs.iter().map(|d| d.display().to_string()).collect::<Vec<_>>().join(", ")
            ),
        ),
    }
}

/// The standard rule directories.
pub fn system_rule_dirs() -> Vec<PathBuf> {
    UDEV_RULE_DIRS.iter().map(PathBuf::from).collect()
}

/// The event camera that opened: model, serial, firmware.
pub fn event_camera(cam: &dyn EventCamera, firmware: Option<&str>) -> Check {
    let i = cam.info();
    Check::new(
        "event camera",
        Status::Pass,
        format!(
            "{} serial {} ({}x{}, {}), firmware {}",
            i.model,
            i.serial,
            i.geometry.width,
            i.geometry.height,
            i.format,
            firmware.unwrap_or("not reported")
        ),
    )
}

/// The frame camera that opened: model, serial, sensor size.
pub fn frame_camera(cam: &dyn FrameCamera) -> Check {
    let i = cam.info();
    Check::new(
        "frame camera",
        Status::Pass,
        format!(
            "{} serial {} ({}x{} sensor)",
            i.model, i.serial, i.width, i.height
        ),
    )
}

/// A camera that did not open: the error, which names the device and what to do.
pub fn not_opened(name: &'static str, error: &str) -> Check {
    Check::new(name, Status::Fail, error)
}

/// The Aravis library loaded at run time (`version`: major, minor, micro), and whether its
/// USB3 Vision async mode is used.
pub fn aravis(version: Option<(u32, u32, u32)>) -> Check {
    match version {
        None => Check::new(
            "aravis",
            Status::Skip,
            "this evshutter was built without Aravis (cargo build --features aravis)",
        ),
        Some((0, minor, micro)) if (minor, micro) < (8, 28) => Check::new(
            "aravis",
            Status::Warn,
            format!(
                "libaravis 0.{minor}.{micro}: USB3 Vision runs in synchronous mode (its async mode \
                 busy-spins and can hang on stop before 0.8.28); fine for one camera"
            ),
        ),
        Some((a, b, c)) => Check::new("aravis", Status::Pass, format!("libaravis {a}.{b}.{c}")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_rule_is_recognised_and_its_absence_explained() {
        let dir = tempfile::tempdir().unwrap();
        let c = udev_rule(&[dir.path().to_path_buf()]);
        assert_eq!(c.status, Status::Fail);
        assert!(
            c.detail
                .contains("scripts/udev/99-evshutter-prophesee.rules"),
            "{}",
            c.detail
        );
        std::fs::copy(
            concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/scripts/udev/99-evshutter-prophesee.rules"
            ),
            dir.path().join("99-evshutter-prophesee.rules"),
        )
        .unwrap();
        assert_eq!(udev_rule(&[dir.path().to_path_buf()]).status, Status::Pass);
        assert_eq!(aravis(Some((0, 8, 26))).status, Status::Warn);
        assert_eq!(aravis(Some((0, 8, 28))).status, Status::Pass);
        assert_eq!(aravis(None).status, Status::Skip);
    }
}
