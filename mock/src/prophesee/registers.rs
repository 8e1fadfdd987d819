//! The emulated sensor's register file and its answers to Treuzell commands: what an EVK4
//! answers on 0x82 for each frame sent on 0x02 (reference notes §2), with every register write
//! and sequence wait recorded in order, so tests compare them with the driver's tables.
use std::collections::HashMap;

use evshutter_rig::prophesee::biases::{self, IMX636_BIASES};
use evshutter_rig::prophesee::protocol::{
    self, prop, SENSOR_DEVICE, TZ_FAILURE_FLAG, TZ_WRITE_FLAG,
};
use evshutter_rig::prophesee::registers::{self, addr, Step};

use super::config::EmulatedConfig;

/// The board register whose write of 1 resets the sensor (ISSD init, §3).
const SENSOR_RESET: u32 = 0x40_0004;

/// The sensor state the stream depends on, plus the log.
#[derive(Debug)]
pub struct RegisterFile {
    values: HashMap<u32, u32>,
    /// Writes and waits, in order.
    pub log: Vec<Step>,
    /// Reads, in order (addresses).
    pub reads: Vec<u32>,
    serial: u64,
    /// Factory bias words, restored by the sensor reset of ISSD init.
    factory: Vec<(u32, u32)>,
    release_version: u32,
    build_date: u32,
    silent: Option<u32>,
}

impl RegisterFile {
    /// A powered-up IMX636: its id registers, factory biases, output and time base off,
    /// trigger-in off (as real cameras start, §8).
    pub fn new(config: &EmulatedConfig) -> Self {
        let mut values = HashMap::new();
        values.insert(addr::CHIP_ID, registers::IMX636_CHIP_ID);
        values.insert(addr::SENSOR_VARIANT, 0);
        values.insert(addr::RO_CTRL, 0x2);
        values.insert(addr::TIME_BASE_CTRL, registers::TIME_BASE_IDLE);
        values.insert(addr::ROI_CTRL, registers::ROI_CTRL_STOPPED);
        values.extend(
            registers::trigger_in(false)
                .iter()
                .filter_map(|s| match *s {
                    Step::Write { addr, value } => Some((addr, value)),
                    _ => None,
                }),
        );
        let factory: Vec<(u32, u32)> = IMX636_BIASES
            .iter()
            .map(|b| {
                let byte = config
                    .factory_biases
                    .iter()
                    .find(|(n, _)| *n == b.name)
                    .map_or(b.default, |&(_, v)| v);
                (b.register, biases::register_value(byte))
            })
            .collect();
        values.extend(factory.iter().copied());
        Self {
            values,
            factory,
            log: Vec::new(),
            reads: Vec::new(),
            serial: config.serial,
            release_version: config.release_version,
            build_date: config.build_date,
            silent: config.faults.silent_register,
        }
    }

    pub fn poke(&mut self, a: u32, v: u32) {
        self.values.insert(a, v);
    }

    pub fn get(&self, a: u32) -> u32 {
        self.values.get(&a).copied().unwrap_or(0)
    }

    /// Output enabled and time base running: the sensor produces events.
    pub fn streaming(&self) -> bool {
        self.get(addr::RO_CTRL) & 0x2 == 0 && self.get(addr::TIME_BASE_CTRL) & 1 == 1
    }

    pub fn trigger_in_enabled(&self) -> bool {
        self.get(addr::TRIGGER_IN) & (1 << 10) != 0
    }

    /// The answer frame to `frame`, or `None` when the device stays silent.
    pub fn answer(&mut self, frame: &[u8]) -> Option<Vec<u8>> {
        let Ok(f) = protocol::parse(frame) else {
            // A frame that does not parse: the firmware answers "unknown".
            return Some(protocol::encode(TZ_FAILURE_FLAG, &[]));
        };
        let words = protocol::words(f.payload);
        let reg32 = prop::DEVICE_REG32;
        let answer = match f.property {
            p if p == reg32 | TZ_WRITE_FLAG => {
                let [dev, base, ref vals @ ..] = words[..] else {
                    return Some(protocol::encode(p | TZ_FAILURE_FLAG, &[]));
                };
                if dev != SENSOR_DEVICE || vals.is_empty() {
                    return Some(protocol::encode(p | TZ_FAILURE_FLAG, &[]));
                }
                for (i, &v) in vals.iter().enumerate() {
                    let a = base + 4 * i as u32;
                    if self.silent == Some(a) {
                        return None;
                    }
                    self.values.insert(a, v);
                    self.log.push(Step::Write { addr: a, value: v });
                    if a == SENSOR_RESET && v == 1 {
                        // The reset reloads the factory trims; what a previous run wrote to
                        // the bias registers is gone.
                        self.values.extend(self.factory.iter().copied());
                    }
                }
                frame.to_vec()
            }
            p if p == reg32 => {
                let [dev, base, n] = words[..] else {
                    return Some(protocol::encode(p | TZ_FAILURE_FLAG, &[]));
                };
                if dev != SENSOR_DEVICE || n == 0 || n > 64 {
                    return Some(protocol::encode(p | TZ_FAILURE_FLAG, &[]));
                }
                let mut out = vec![dev, base];
                for i in 0..n {
                    let a = base + 4 * i;
                    self.reads.push(a);
                    out.push(self.get(a));
                }
                protocol::encode_words(p, &out)
            }
            prop::SERIAL => protocol::encode_words(
                prop::SERIAL,
                &[self.serial as u32, (self.serial >> 32) as u32],
            ),
            prop::RELEASE_VERSION => protocol::encode_words(f.property, &[self.release_version]),
            prop::BUILD_DATE => protocol::encode_words(f.property, &[self.build_date]),
            prop::DEVICES => protocol::encode_words(f.property, &[1]),
            prop::DEVICE_COMPATIBLE => {
                protocol::encode(f.property, b"psee,ccam5_imx636\0psee,ccam5_gen42\0")
            }
            prop::DEVICE_NAME => protocol::encode(f.property, b"CCam5 Imx636 Event-Based Camera\0"),
            _ => protocol::encode(TZ_FAILURE_FLAG, &[]),
        };
        Some(answer)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn answers_reads_writes_and_unknown_commands() {
        let mut r = RegisterFile::new(&EmulatedConfig::default());
        let a = r
            .answer(&protocol::register_read(addr::CHIP_ID, 1))
            .unwrap();
        assert_eq!(a.len(), 20);
        assert_eq!(protocol::le32(&a, 16), registers::IMX636_CHIP_ID);
        let w = protocol::register_write(0x9028, &[0]);
        assert_eq!(r.answer(&w).unwrap(), w, "a write answer echoes it");
        assert_eq!(
            r.log,
            [Step::Write {
                addr: 0x9028,
                value: 0
            }]
        );
        let s = r.answer(&protocol::encode(prop::SERIAL, &[])).unwrap();
        assert_eq!((s.len(), protocol::le32(&s, 8)), (16, 0x4A2F));
        let u = r.answer(&protocol::encode(0x1234, &[])).unwrap();
        assert_eq!(protocol::le32(&u, 0), TZ_FAILURE_FLAG);
    }
}
