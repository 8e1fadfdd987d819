//! Editing trigger edges inside an EVT 3.0 byte stream: removing and duplicating EXT_TRIGGER
//! words (type 0xA), and filtering channels whose trigger-in is disabled.
//!
//! Every EVT 3.0 word names its own type in its top four bits, so a trigger word is found
//! without decoding anything else. A packet may end in the middle of a word; the editor tracks
//! the stream's word phase across packets and leaves a word split between two packets as it is.
use evshutter_rig::rng::SplitMix64;

use crate::faults::{EventFaults, FaultLog};
use crate::rng::fault_stream;

const EXT_TRIGGER: u16 = 0xA;

pub(crate) struct TriggerEditor {
    missing: SplitMix64,
    duplicate: SplitMix64,
    p_missing: f64,
    p_duplicate: f64,
    spacing: u32,
    /// Edges seen since the last fault.
    since_fault: u32,
    /// The stream so far has an odd number of bytes: the next packet starts mid-word.
    odd: bool,
}

impl TriggerEditor {
    pub fn new(faults: &EventFaults) -> Self {
        Self {
            missing: fault_stream(faults.seed, 11),
            duplicate: fault_stream(faults.seed, 12),
            p_missing: faults.missing_edge,
            p_duplicate: faults.duplicate_edge,
            spacing: faults.edge_fault_spacing,
            since_fault: faults.edge_fault_spacing,
            odd: false,
        }
    }

    fn active(&self, enabled: &[bool; 16]) -> bool {
        self.p_missing > 0.0 || self.p_duplicate > 0.0 || enabled.iter().any(|&e| !e)
    }

    /// Applies the edge faults and the channel filter to one packet, in place.
    pub fn edit(&mut self, packet: &mut Vec<u8>, enabled: &[bool; 16], log: &mut FaultLog) {
        let start_odd = self.odd;
        self.odd ^= packet.len() % 2 == 1;
        if !self.active(enabled) {
            return;
        }
        let skip = start_odd as usize;
        let mut out = Vec::with_capacity(packet.len() + 16);
        out.extend_from_slice(&packet[..skip.min(packet.len())]);
        let mut i = skip;
        while i + 1 < packet.len() {
            let w = u16::from_le_bytes([packet[i], packet[i + 1]]);
            let pair = [packet[i], packet[i + 1]];
            i += 2;
            if w >> 12 != EXT_TRIGGER {
                out.extend_from_slice(&pair);
                continue;
            }
            let channel = ((w >> 8) & 0xF) as usize;
            if !enabled[channel] {
                log.edges_filtered += 1;
                continue;
            }
            let may_fault = self.since_fault >= self.spacing;
            self.since_fault = self.since_fault.saturating_add(1);
            if may_fault && self.missing.chance(self.p_missing) {
                log.edges_removed += 1;
                self.since_fault = 0;
                continue;
            }
            out.extend_from_slice(&pair);
            if may_fault && self.duplicate.chance(self.p_duplicate) {
                out.extend_from_slice(&pair);
                log.edges_duplicated += 1;
                self.since_fault = 0;
            }
        }
        out.extend_from_slice(&packet[i..]);
        *packet = out;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn words(ws: &[u16]) -> Vec<u8> {
        ws.iter().flat_map(|w| w.to_le_bytes()).collect()
    }

    #[test]
    fn filters_disabled_channels_and_keeps_other_words() {
        let mut e = TriggerEditor::new(&EventFaults::default());
        let mut enabled = [true; 16];
        enabled[6] = false;
        let mut log = FaultLog::default();
        let mut p = words(&[0x8001, 0xA601, 0x6005, 0xA001, 0xA600]);
        e.edit(&mut p, &enabled, &mut log);
        assert_eq!(p, words(&[0x8001, 0x6005, 0xA001]));
        assert_eq!(log.edges_filtered, 2);
    }

    #[test]
    fn faults_are_counted_and_spaced() {
        let faults = EventFaults {
            seed: 3,
            missing_edge: 0.5,
            duplicate_edge: 0.5,
            edge_fault_spacing: 2,
            ..EventFaults::default()
        };
        let mut e = TriggerEditor::new(&faults);
        let mut log = FaultLog::default();
        let input: Vec<u16> = (0..200).map(|i| 0xA600 | (i % 2)).collect();
        let mut p = words(&input);
        e.edit(&mut p, &[true; 16], &mut log);
        assert!(
            log.edges_removed > 10 && log.edges_duplicated > 10,
            "{log:?}"
        );
        assert_eq!(
            p.len() / 2,
            200 - log.edges_removed as usize + log.edges_duplicated as usize
        );
    }

    #[test]
    fn a_word_split_across_packets_is_left_alone() {
        let mut enabled = [true; 16];
        enabled[0] = false;
        let mut e = TriggerEditor::new(&EventFaults::default());
        let mut log = FaultLog::default();
        let all = words(&[0x8001, 0xA001, 0xA001]);
        let (mut a, mut b) = (all[..3].to_vec(), all[3..].to_vec());
        e.edit(&mut a, &enabled, &mut log);
        e.edit(&mut b, &enabled, &mut log);
        // The first trigger word straddles the packets and survives; the second is filtered.
        assert_eq!([a, b].concat(), words(&[0x8001, 0xA001]));
        assert_eq!(log.edges_filtered, 1);
    }
}
