//! IMX636 register sequences as data (reference notes §3 and §5).
//!
//! Every sequence the driver sends is a list of [`Step`]s built here and nowhere else, so the
//! tests can compare the exact (address, value) writes the emulated camera saw with these
//! tables, and a reader can check each table against the notes section its doc cites.
//! Addresses are sensor-relative, as in OpenEB's IMX636 register map; `0x400004` is a board
//! register. Waits are kept even below a millisecond (OpenEB rounds those to 0; the notes say
//! to keep them, as neuromorphic-drivers does).
use std::time::Duration;

use super::biases;

/// One step of a register sequence.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Step {
    Write { addr: u32, value: u32 },
    Wait { us: u32 },
}

impl Step {
    pub fn duration(self) -> Duration {
        match self {
            Self::Wait { us } => Duration::from_micros(us as u64),
            Self::Write { .. } => Duration::ZERO,
        }
    }
}

impl std::fmt::Display for Step {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match *self {
            Self::Write { addr, value } => write!(f, "0x{addr:04X} = 0x{value:08X}"),
            Self::Wait { us } => write!(f, "wait {us} µs"),
        }
    }
}

const fn w(addr: u32, value: u32) -> Step {
    Step::Write { addr, value }
}

const fn wait_us(us: u32) -> Step {
    Step::Wait { us }
}

/// Register addresses the driver and the emulated camera both name.
pub mod addr {
    /// `roi_ctrl`: bit1 roi_td_en, bit5 shadow_trigger, bit6 ROI (1) / RONI (0), bit10 px_td_rstn.
    pub const ROI_CTRL: u32 = 0x0004;
    pub const CHIP_ID: u32 = 0x0014;
    pub const ANALOG_CTRL: u32 = 0x002C;
    pub const DIG_PAD2_CTRL: u32 = 0x0044;
    /// `edf/Reserved_7004`: bit 10 enables trigger-in.
    pub const TRIGGER_IN: u32 = 0x7004;
    pub const READOUT_CTRL: u32 = 0x9000;
    pub const TIME_BASE_CTRL: u32 = 0x9008;
    /// `ro_ctrl`: bit 1 set = output disabled.
    pub const RO_CTRL: u32 = 0x9028;
    pub const MIPI_CONTROL: u32 = 0xB000;
    pub const SENSOR_VARIANT: u32 = 0xF128;
    /// The 40 column mask words start here.
    pub const ROI_X: u32 = 0x2000;
    /// The 23 row mask words start here.
    pub const ROI_Y: u32 = 0x4000;
    /// The 64 pixel-mask registers start here.
    pub const PIXEL_MASK: u32 = 0x9100;
    pub const ERC_CTRL: u32 = 0x6000;
    pub const ERC_DELAY_FIFO: u32 = 0x6004;
    pub const ERC_REFERENCE_PERIOD: u32 = 0x6008;
    pub const ERC_TARGET_RATE: u32 = 0x600C;
    pub const ERC_ENABLE: u32 = 0x6028;
    pub const ERC_LUT_LOAD: u32 = 0x602C;
    pub const ERC_T_DROPPING: u32 = 0x6050;
    pub const ERC_H_DROPPING: u32 = 0x6060;
    pub const ERC_V_DROPPING: u32 = 0x6070;
    pub const ERC_T_DROP_LUT: u32 = 0x6400;
    pub const ERC_LUT: u32 = 0x6800;
    pub const AFK_CTRL: u32 = 0xC000;
    pub const STC_CTRL: u32 = 0xD000;
    pub const STC_PARAM: u32 = 0xD004;
}

/// IMX636 identity (§2 "IMX636 detection"): `0x0014 == 0xA0401806` and `(0xF128 & 3) == 0`.
pub const IMX636_CHIP_ID: u32 = 0xA040_1806;

/// `roi_ctrl` while stopped (§3 "ISSD stop" 1) and while streaming (`px_td_rstn` set, §3
/// "ISSD start" 5).
pub const ROI_CTRL_STOPPED: u32 = 0xF000_5042;
pub const ROI_CTRL_RUNNING: u32 = 0xF000_5442;
/// `shadow_trigger` (bit 5): latches newly written ROI masks.
pub const ROI_SHADOW_TRIGGER: u32 = 1 << 5;

/// `time_base_ctrl` with the time base stopped (§3 "ISSD init": `0x9008 = 0x644`).
pub const TIME_BASE_IDLE: u32 = 0x644;

/// §3 "ISSD init", in the notes' order: the reset steps 1–4 with OpenEB's waits, then the
/// writes the notes list among the MIPI/PLL setup. The notes do not reproduce OpenEB's whole
/// table (about 60 writes in `imx636_evk3_issd.h`); writes the notes do not list are not sent.
pub const ISSD_INIT: &[Step] = &[
    w(0x001C, 1),
    wait_us(1_000_000),
    w(0x40_0004, 1),
    wait_us(500_000),
    w(0x40_0004, 0),
    wait_us(1_000_000),
    w(addr::MIPI_CONTROL, 0x158),
    wait_us(300),
    // MIPI packet size, frame blanking, frame period.
    w(0xB020, 0x2000),
    w(0xB030, 0x3E80),
    w(0xB028, 0xFA0),
    w(addr::MIPI_CONTROL, 0x2F9),
    w(0x7008, 1),
    // edf/pipeline_control, eoi.
    w(0x7000, 0x0007_0001),
    w(0x8000, 0x0001_E085),
    w(addr::TIME_BASE_CTRL, TIME_BASE_IDLE),
    w(addr::ROI_CTRL, ROI_CTRL_STOPPED),
    // spare0, bias_diff.
    w(0x0018, 0x200),
    w(0x1014, 0x11A1_504D),
    // ro_fsm_ctrl, then readout_ctrl.
    w(0x9004, 0),
    wait_us(1_000),
    w(addr::READOUT_CTRL, 0x200),
];

/// §3 "ISSD destroy": the analog part, then the digital part.
pub const ISSD_DESTROY: &[Step] = &[
    w(0x0070, 0x0040_0008),
    w(0x006C, 0x0EE4_7114),
    wait_us(500),
    w(0xA00C, 0x0002_0400),
    wait_us(500),
    w(0xA010, 0x0000_8068),
    wait_us(200),
    w(0x1104, 0),
    wait_us(200),
    w(0xA020, 0x50),
    wait_us(200),
    w(0xA004, 0x000B_0500),
    wait_us(200),
    w(0xA008, 0x2404),
    wait_us(200),
    w(0xA000, 0x000B_0500),
    w(0xB044, 0),
    w(0xB004, 0xA),
    w(0xB040, 0xE),
    w(0xB0C8, 0),
    w(0xB040, 0x6),
    w(0xB040, 0x4),
    w(0x0000, 0x4F00_6442),
    w(0x0000, 0x0F00_6442),
    w(0x00B8, 0x401),
    w(0x00B8, 0x400),
    w(0xB07C, 0),
];

/// §3 open order, step 6 (as far as the notes give register facts, §5 "Other blocks"): the
/// anti-flicker filter bypassed (`0xC000 = 0b101`), STC/Trail disabled (`0xD004` en = 0) and
/// bypassed (`0xD000` bit 2). The thermometer/illuminometer set-up has no register facts in
/// the notes and is not sent.
pub const FILTERS_BYPASSED: &[Step] = &[
    w(addr::AFK_CTRL, 0b101),
    w(addr::STC_PARAM, 0),
    w(addr::STC_CTRL, 1 << 2),
];

/// How the sensor's 1 µs time base is clocked (§3 "Time base").
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ClockMode {
    /// Its own clock (OpenEB standalone).
    #[default]
    Internal,
    /// Its own clock, driving Sync Out for slaves (OpenEB master).
    SyncMaster,
    /// Locked to Sync In (OpenEB slave). Open the slave first, about 1 s before the master.
    SyncSlave,
}

impl ClockMode {
    /// `time_base_ctrl` while streaming in this mode.
    pub fn time_base_running(self) -> u32 {
        match self {
            Self::Internal => 0x645,
            Self::SyncMaster => 0x64F,
            Self::SyncSlave => 0x64B,
        }
    }
}

impl std::str::FromStr for ClockMode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "internal" | "standalone" => Ok(Self::Internal),
            "master" => Ok(Self::SyncMaster),
            "slave" => Ok(Self::SyncSlave),
            other => Err(format!(
                "clock mode `{other}`: expected internal, master or slave"
            )),
        }
    }
}

/// §3 "ISSD start" for `mode`.
pub fn issd_start(mode: ClockMode) -> Vec<Step> {
    let mut s = vec![w(addr::MIPI_CONTROL, 0x2F9), w(addr::RO_CTRL, 0)];
    match mode {
        ClockMode::Internal => s.push(w(addr::TIME_BASE_CTRL, 0x645)),
        ClockMode::SyncMaster => s.extend([
            w(addr::TIME_BASE_CTRL, 0x64E),
            w(addr::DIG_PAD2_CTRL, 0xCCFC_FCCF),
            wait_us(1_000),
            w(addr::TIME_BASE_CTRL, 0x64F),
        ]),
        ClockMode::SyncSlave => s.extend([
            w(addr::TIME_BASE_CTRL, 0x64B),
            w(addr::DIG_PAD2_CTRL, 0xCCFF_FCCF),
        ]),
    }
    s.extend([
        w(addr::ANALOG_CTRL, 0x0022_C724),
        w(addr::ROI_CTRL, ROI_CTRL_RUNNING),
    ]);
    s
}

/// §3 "ISSD stop" for `mode`: step 4 clears bit 0 of the running `time_base_ctrl` value.
pub fn issd_stop(mode: ClockMode) -> Vec<Step> {
    vec![
        w(addr::ROI_CTRL, ROI_CTRL_STOPPED),
        w(addr::ANALOG_CTRL, 0x0022_C324),
        w(addr::RO_CTRL, 0x2),
        wait_us(1_000),
        w(addr::TIME_BASE_CTRL, mode.time_base_running() & !1),
        w(addr::MIPI_CONTROL, 0x2F8),
        wait_us(300),
    ]
}

/// §5 "Trigger-in enable": neuromorphic-drivers' whole-word write, `0x1FF | en << 10 |
/// 0b11000 << 11` (0xC5FF enabled, 0xC1FF disabled). IMX636 has one channel, Main = 0.
pub fn trigger_in(enabled: bool) -> Vec<Step> {
    vec![w(
        addr::TRIGGER_IN,
        0x1FF | (enabled as u32) << 10 | 0b11000 << 11,
    )]
}

/// ERC reference period, µs (OpenEB default; the notes require ≤ 200 µs).
pub const ERC_PERIOD_US: u32 = 200;
/// Events per period at most (`CD_EVENT_COUNT_MAX`).
pub const ERC_MAX_EVENTS_PER_PERIOD: u32 = 640_000;

/// The rates an ERC limit can be, events/s: one event per period up to the maximum.
pub fn erc_rate_range() -> std::ops::RangeInclusive<u64> {
    let per_s = 1_000_000 / ERC_PERIOD_US as u64;
    per_s..=ERC_MAX_EVENTS_PER_PERIOD as u64 * per_s
}

/// Events per reference period for a limit of `events_per_s` (rounded; `None` when outside
/// [`erc_rate_range`]).
pub fn erc_events_per_period(events_per_s: u64) -> Option<u32> {
    let range = erc_rate_range();
    if !range.contains(&events_per_s) {
        return None;
    }
    let n = (events_per_s * ERC_PERIOD_US as u64 + 500_000) / 1_000_000;
    Some(n.clamp(1, ERC_MAX_EVENTS_PER_PERIOD as u64) as u32)
}

/// §5 "ERC": the limit of the event-rate controller (`None` = off). The period and target
/// are written either way; `erc_enable` bit 0 and `t_dropping_control` say whether it limits.
pub fn erc_rate(events_per_period: Option<u32>) -> Vec<Step> {
    let on = events_per_period.is_some();
    vec![
        w(addr::ERC_REFERENCE_PERIOD, ERC_PERIOD_US),
        w(
            addr::ERC_TARGET_RATE,
            events_per_period.unwrap_or(ERC_MAX_EVENTS_PER_PERIOD),
        ),
        w(addr::ERC_ENABLE, 0b10 | on as u32),
        w(addr::ERC_T_DROPPING, on as u32),
    ]
}

/// §5 "ERC" at open: off while configuring, the delay FIFO, no h/v dropping, the LUT load
/// (230 words of `0x08080808`, then the 256-word `t_drop_lut` `((2i+1) << 16) | 2i`), the rate,
/// and finally `0x155401`.
pub fn erc_init(events_per_period: Option<u32>) -> Vec<Step> {
    let mut s = vec![
        w(addr::ERC_CTRL, 0x15_5400),
        w(addr::ERC_DELAY_FIFO, 1),
        w(addr::ERC_H_DROPPING, 0),
        w(addr::ERC_V_DROPPING, 0),
        w(addr::ERC_LUT_LOAD, 1),
    ];
    s.extend((0..230).map(|i| w(addr::ERC_LUT + 4 * i, 0x0808_0808)));
    s.push(w(addr::ERC_LUT_LOAD, 2));
    s.extend((0..256).map(|i| w(addr::ERC_T_DROP_LUT + 4 * i, ((2 * i + 1) << 16) | (2 * i))));
    s.extend(erc_rate(events_per_period));
    s.push(w(addr::ERC_CTRL, 0x15_5401));
    s
}

/// A rectangular region of interest, inclusive pixel bounds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Roi {
    pub x0: u16,
    pub y0: u16,
    pub x1: u16,
    pub y1: u16,
}

impl std::str::FromStr for Roi {
    type Err = String;
    /// `X0,Y0,X1,Y1` (inclusive).
    fn from_str(s: &str) -> Result<Self, String> {
        let v: Vec<u16> = s
            .split(',')
            .map(|p| p.trim().parse::<u16>())
            .collect::<Result<_, _>>()
            .map_err(|_| format!("ROI `{s}`: expected X0,Y0,X1,Y1 (non-negative integers)"))?;
        let [x0, y0, x1, y1] = v[..] else {
            return Err(format!("ROI `{s}`: expected four numbers X0,Y0,X1,Y1"));
        };
        Ok(Self { x0, y0, x1, y1 })
    }
}

impl std::fmt::Display for Roi {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{},{},{},{}", self.x0, self.y0, self.x1, self.y1)
    }
}

/// Column mask words (1280 columns).
pub const ROI_X_WORDS: u32 = 40;
/// Row mask words (736 bits for 720 rows).
pub const ROI_Y_WORDS: u32 = 23;

/// §5 "Other blocks", ROI: the 40 column and 23 row mask words, then `roi_ctrl` with the shadow
/// trigger to latch them (`running`: the `roi_ctrl` base value of a streaming sensor).
///
/// Convention (OpenEB's): bit `b` of word `i` is line `32 i + b`; the written word is the
/// bitwise NOT of the lines kept, and the top 16 bits of row word 22 (rows 720..735, which do
/// not exist) are forced to 1. `None` keeps the whole sensor. neuromorphic-drivers orders the
/// row words and bits differently; the notes do not say which matches the silicon, so this is
/// unverified on a camera.
pub fn roi(window: Option<Roi>, running: bool) -> Vec<Step> {
    let (x, y) = match window {
        Some(r) => (r.x0 as u32..=r.x1 as u32, r.y0 as u32..=r.y1 as u32),
        None => (0..=1279, 0..=719),
    };
    let word = |i: u32, keep: &std::ops::RangeInclusive<u32>| -> u32 {
        let kept = (0..32).fold(0u32, |acc, b| {
            acc | ((keep.contains(&(32 * i + b)) as u32) << b)
        });
        !kept
    };
    let mut s: Vec<Step> = (0..ROI_X_WORDS)
        .map(|i| w(addr::ROI_X + 4 * i, word(i, &x)))
        .collect();
    s.extend((0..ROI_Y_WORDS).map(|i| {
        let v = word(i, &y);
        w(
            addr::ROI_Y + 4 * i,
            if i == ROI_Y_WORDS - 1 {
                v | 0xFFFF_0000
            } else {
                v
            },
        )
    }));
    let base = if running {
        ROI_CTRL_RUNNING
    } else {
        ROI_CTRL_STOPPED
    };
    s.push(w(addr::ROI_CTRL, base | ROI_SHADOW_TRIGGER));
    s
}

/// The 64 pixel masks (`0x9100 + 4 i`), all off (enable bit 31 clear): part of the full
/// configuration written at open (§3 open order, step 11).
pub fn pixel_masks_off() -> Vec<Step> {
    (0..64).map(|i| w(addr::PIXEL_MASK + 4 * i, 0)).collect()
}

/// Bias writes: `(register, byte)` pairs as register values (§4).
pub fn bias_writes(values: &[(u32, u8)]) -> Vec<Step> {
    values
        .iter()
        .map(|&(reg, byte)| w(reg, biases::register_value(byte)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn value_of(steps: &[Step], a: u32) -> Vec<u32> {
        steps
            .iter()
            .filter_map(|s| match *s {
                Step::Write { addr, value } if addr == a => Some(value),
                _ => None,
            })
            .collect()
    }

    #[test]
    fn start_and_stop_follow_the_notes() {
        assert_eq!(
            issd_start(ClockMode::Internal),
            [
                w(0xB000, 0x2F9),
                w(0x9028, 0),
                w(0x9008, 0x645),
                w(0x002C, 0x0022_C724),
                w(0x0004, 0xF000_5442)
            ]
        );
        assert_eq!(
            value_of(&issd_start(ClockMode::SyncMaster), 0x9008),
            [0x64E, 0x64F]
        );
        assert_eq!(
            value_of(&issd_start(ClockMode::SyncSlave), 0x0044),
            [0xCCFF_FCCF]
        );
        assert_eq!(value_of(&issd_stop(ClockMode::Internal), 0x9008), [0x644]);
        assert_eq!(value_of(&issd_stop(ClockMode::SyncMaster), 0x9008), [0x64E]);
        assert_eq!(trigger_in(true), [w(0x7004, 0xC5FF)]);
        assert_eq!(trigger_in(false), [w(0x7004, 0xC1FF)]);
    }

    #[test]
    fn erc_limits_and_tables() {
        assert_eq!(erc_events_per_period(20_000_000), Some(4_000));
        assert_eq!(erc_events_per_period(4_999), None);
        assert_eq!(erc_events_per_period(3_200_000_000), Some(640_000));
        assert_eq!(erc_events_per_period(3_200_000_001), None);
        let init = erc_init(Some(4_000));
        assert_eq!(init.len(), 5 + 230 + 1 + 256 + 4 + 1);
        assert_eq!(value_of(&init, 0x6400 + 4 * 255), [(511 << 16) | 510]);
        assert_eq!(value_of(&init, 0x6000), [0x15_5400, 0x15_5401]);
        assert_eq!(erc_rate(None)[2..], [w(0x6028, 2), w(0x6050, 0)]);
    }

    #[test]
    fn roi_masks_keep_the_window() {
        let s = roi(
            Some(Roi {
                x0: 33,
                y0: 0,
                x1: 64,
                y1: 703,
            }),
            false,
        );
        assert_eq!(s.len(), 40 + 23 + 1);
        // Columns 33..=63 kept in word 1, column 64 in word 2.
        assert_eq!(value_of(&s, 0x2004), [!0xFFFF_FFFEu32]);
        assert_eq!(value_of(&s, 0x2008), [!1u32]);
        assert_eq!(value_of(&s, 0x2000), [u32::MAX]);
        // Rows 0..=703 fill words 0..=21; word 22 keeps nothing and has its top half forced.
        assert_eq!(value_of(&s, 0x4000), [0]);
        assert_eq!(value_of(&s, 0x4058), [u32::MAX]);
        assert_eq!(value_of(&roi(None, false), 0x4058), [0xFFFF_0000]);
        assert_eq!(s.last(), Some(&w(0x0004, 0xF000_5062)));
        assert_eq!("1,2,3,4".parse::<Roi>().unwrap().to_string(), "1,2,3,4");
        assert!("1,2,3".parse::<Roi>().is_err());
    }
}
