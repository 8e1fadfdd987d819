//! The Fake camera made to look like a Blackfly S where it matters for configuration.
//!
//! Aravis's fake camera (in-process `Fake_1`, and the GigE simulator) has no digital I/O and no
//! chunk features. Its GenICam description is plain XML over 64 KiB of register memory, and
//! unused addresses are ordinary read/write memory, so features added to the XML store and read
//! back their values: a `LineSelector` with per-line `LineMode`, `LineInverter`, `LineSource`
//! and `V3_3Enable` (registers indexed by the selected line), and `ChunkModeActive`,
//! `ChunkSelector`, `ChunkEnable`, `AcquisitionFrameRateEnable` and `TriggerOverlap`. No behaviour is attached (no strobe, no chunk payload); the
//! point is that configuration code paths run against a real GenICam node tree.
use std::fmt::Write as _;
use std::path::Path;

use aravis::FakeCamera;

/// First register address used by the extra nodes (far above the stock ones, below 64 KiB).
const BASE: u32 = 0x8000;

/// The stock Fake-camera XML with the line and chunk nodes added.
pub fn blackfly_like_xml() -> String {
    let stock = FakeCamera::new("xml-source").genicam_xml().0.to_string();
    let extra = extra_nodes();
    match stock.rfind("</RegisterDescription>") {
        Some(at) => format!("{}{extra}{}", &stock[..at], &stock[at..]),
        None => stock,
    }
}

/// Writes [`blackfly_like_xml`] to `path` and makes Fake cameras created from now on use it.
pub fn install_blackfly_like_xml(path: &Path) -> std::io::Result<()> {
    std::fs::write(path, blackfly_like_xml())?;
    super::interfaces::set_fake_genicam_file(Some(path));
    Ok(())
}

fn enumeration(name: &str, entries: &[(&str, u32)], register: &str) -> String {
    let mut s = format!("\t<Enumeration Name=\"{name}\" NameSpace=\"Standard\">\n");
    for (e, v) in entries {
        let _ = writeln!(
            s,
            "\t\t<EnumEntry Name=\"{e}\" NameSpace=\"Standard\"><Value>{v}</Value></EnumEntry>"
        );
    }
    let _ = writeln!(s, "\t\t<pValue>{register}</pValue>\n\t</Enumeration>");
    s
}

fn boolean(name: &str, register: &str) -> String {
    format!(
        "\t<Boolean Name=\"{name}\" NameSpace=\"Standard\">\n\t\t<pValue>{register}</pValue>\n\t\t<OnValue>1</OnValue>\n\t\t<OffValue>0</OffValue>\n\t</Boolean>\n"
    )
}

/// A 4-byte register; `index`: a selector whose value picks one of several copies 4 bytes apart.
fn register(name: &str, address: u32, index: Option<&str>) -> String {
    let index = index.map_or(String::new(), |i| {
        format!("\t\t<pIndex Offset=\"4\">{i}</pIndex>\n")
    });
    format!(
        "\t<IntReg Name=\"{name}\" NameSpace=\"Custom\">\n\t\t<Address>{address:#x}</Address>\n{index}\t\t<Length>4</Length>\n\t\t<AccessMode>RW</AccessMode>\n\t\t<pPort>Device</pPort>\n\t\t<Sign>Unsigned</Sign>\n\t\t<Endianess>BigEndian</Endianess>\n\t</IntReg>\n"
    )
}

fn extra_nodes() -> String {
    let lines = [("Line0", 0), ("Line1", 1), ("Line2", 2), ("Line3", 3)];
    let mut s = String::from("\n\t<!-- evshutter: Blackfly-S-like digital I/O and chunks -->\n");
    s += &enumeration("LineSelector", &lines, "LineSelectorRegister");
    s += &register("LineSelectorRegister", BASE, None);
    s += &enumeration(
        "LineMode",
        &[("Input", 0), ("Output", 1)],
        "LineModeRegister",
    );
    s += &register(
        "LineModeRegister",
        BASE + 0x10,
        Some("LineSelectorRegister"),
    );
    s += &boolean("LineInverter", "LineInverterRegister");
    s += &register(
        "LineInverterRegister",
        BASE + 0x20,
        Some("LineSelectorRegister"),
    );
    s += &boolean("V3_3Enable", "V3_3EnableRegister");
    s += &register(
        "V3_3EnableRegister",
        BASE + 0x30,
        Some("LineSelectorRegister"),
    );
    s += &enumeration(
        "LineSource",
        &[
            ("Off", 0),
            ("ExposureActive", 1),
            ("FrameTriggerWait", 2),
            ("UserOutput0", 3),
        ],
        "LineSourceRegister",
    );
    s += &register(
        "LineSourceRegister",
        BASE + 0x40,
        Some("LineSelectorRegister"),
    );
    // Blackfly S trigger features the stock description lacks.
    s += &boolean(
        "AcquisitionFrameRateEnable",
        "AcquisitionFrameRateEnableRegister",
    );
    s += &register("AcquisitionFrameRateEnableRegister", BASE + 0x80, None);
    s += &enumeration(
        "TriggerOverlap",
        &[("Off", 0), ("ReadOut", 1)],
        "TriggerOverlapRegister",
    );
    s += &register("TriggerOverlapRegister", BASE + 0x90, None);
    s += &boolean("ChunkModeActive", "ChunkModeActiveRegister");
    s += &register("ChunkModeActiveRegister", BASE + 0x50, None);
    s += &enumeration(
        "ChunkSelector",
        &[("FrameID", 0), ("Timestamp", 1), ("ExposureTime", 2)],
        "ChunkSelectorRegister",
    );
    s += &register("ChunkSelectorRegister", BASE + 0x60, None);
    s += &boolean("ChunkEnable", "ChunkEnableRegister");
    s += &register(
        "ChunkEnableRegister",
        BASE + 0x70,
        Some("ChunkSelectorRegister"),
    );
    s
}
