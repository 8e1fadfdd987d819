//! `evshutter devices`: the Prophesee cameras connected over USB. A machine without USB (no
//! `/sys/bus/usb`, as in many containers) has none: that is a note, not an error.
use anyhow::{bail, Result};
use clap::Args;
use evshutter::rig::prophesee::{list_cameras, LinkSpeed, UsbBackend};
use serde_json::json;

#[derive(Args)]
pub struct DevicesArgs {
    /// Only list what USB enumeration shows; do not open cameras to read their system id and
    /// serial.
    #[arg(long)]
    no_probe: bool,
    /// USB library: nusb, or rusb (libusb; needs a build with `--features rusb`).
    #[arg(long, default_value = "nusb")]
    backend: String,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

fn backend(name: &str) -> Result<Box<dyn UsbBackend>> {
    match name {
        "nusb" => Ok(Box::new(evshutter::rig::prophesee::NusbBackend)),
        #[cfg(feature = "rusb")]
        "rusb" => Ok(Box::new(evshutter::rig::prophesee::RusbBackend)),
        #[cfg(not(feature = "rusb"))]
        "rusb" => bail!("this evshutter was built without the rusb backend (cargo feature `rusb`)"),
        other => bail!("--backend {other}: expected nusb or rusb"),
    }
}

pub fn run(args: DevicesArgs) -> Result<()> {
    let backend = backend(&args.backend)?;
    let list = list_cameras(&*backend, !args.no_probe)
        .map_err(|e| anyhow::anyhow!("listing USB devices ({}): {e}", backend.name()))?;
    if args.json {
        let cameras: Vec<_> = list
            .cameras
            .iter()
            .map(|c| {
                let id = c.identity.as_ref().ok();
                json!({
                    "name": c.known.name,
                    "vendor_id": format!("{:04x}", c.usb.vendor_id),
                    "product_id": format!("{:04x}", c.usb.product_id),
                    "bus": c.usb.bus,
                    "address": c.usb.address,
                    "speed_mbit_s": c.usb.speed.map(LinkSpeed::mbit_per_s),
                    "serial": c.serial(),
                    "system": id.map(|i| i.system.to_string()),
                    "release_version": id.and_then(|i| i.release_version).map(|v| format!("0x{v:X}")),
                    "supported": c.known.supported,
                    "error": c.identity.as_ref().err(),
                })
            })
            .collect();
        outln!(
            "{}",
            serde_json::to_string_pretty(&json!({ "cameras": cameras, "note": list.note }))?
        );
        return Ok(());
    }
    if list.cameras.is_empty() {
        outln!("no Prophesee cameras found");
        if let Some(note) = &list.note {
            outln!("note: {note}");
        }
        return Ok(());
    }
    for c in &list.cameras {
        out!(
            "{} ({:04x}:{:04x}) at {}",
            c.known.name,
            c.usb.vendor_id,
            c.usb.product_id,
            c.usb.location()
        );
        if let Some(s) = c.usb.speed {
            out!(", {} Mbit/s", s.mbit_per_s());
        }
        outln!();
        match &c.identity {
            Ok(id) => {
                out!("  serial {}, {}", id.serial_string(), id.system);
                if let Some(v) = id.release_version {
                    out!(", firmware 0x{v:X}");
                }
                outln!();
                if let Some(name) = &id.device_name {
                    outln!("  sensor: {name}");
                }
            }
            Err(e) if args.no_probe => {
                let _ = e;
                if let Some(s) = &c.usb.serial {
                    outln!("  USB serial {s}");
                }
            }
            Err(e) => outln!("  {e}"),
        }
        if c.usb.speed.is_some_and(|s| s.mbit_per_s() < 5_000) {
            outln!("  warning: slower than SuperSpeed (use a USB 3 port and cable)");
        }
        if !c.known.supported {
            outln!("  (listed only: this driver streams from IMX636 cameras)");
        }
    }
    Ok(())
}
