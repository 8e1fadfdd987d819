//! The assembler's recent events: the tap's packets kept as they came (time-sorted, one after
//! another), dropped whole from the front once no frame needs them.
//!
//! Why not one buffer: a frame may wait up to half a second for its strobe edges, so the
//! window holds hundreds of milliseconds of events — millions at EVK4 rates. Trimming one
//! contiguous buffer moves everything behind the cut (tens of MB each time, a stall long enough
//! to show in the preview's p95 latency); dropping packets moves nothing.
use std::collections::VecDeque;

use evshutter_rig::events::EventBuffer;

#[derive(Default)]
pub struct EventWindow {
    packets: VecDeque<EventBuffer>,
    /// The latest event time dropped: a range starting at or before it is not whole.
    dropped_through: Option<i64>,
}

impl EventWindow {
    /// Appends a packet (its events at or after every event already held).
    pub fn push(&mut self, packet: EventBuffer) {
        if !packet.is_empty() {
            self.packets.push_back(packet);
        }
    }

    /// The earliest event time held.
    pub fn first_t(&self) -> Option<i64> {
        self.packets.front().and_then(|p| p.t.first().copied())
    }

    /// A copy of the events with `t_begin ≤ t < t_end`.
    pub fn time_range(&self, t_begin: i64, t_end: i64) -> EventBuffer {
        let mut out = EventBuffer::new();
        for p in &self.packets {
            let (Some(&first), Some(&last)) = (p.t.first(), p.t.last()) else {
                continue;
            };
            if last < t_begin {
                continue;
            }
            if first >= t_end {
                break;
            }
            out.extend_from_slice(p.time_range(t_begin, t_end));
        }
        out
    }

    /// Drops the packets whose every event is before `t` (a packet that straddles `t` stays
    /// whole: at most one packet more than needed).
    pub fn drop_before(&mut self, t: i64) {
        while let Some(&last) = self.packets.front().and_then(|p| p.t.last()) {
            if last >= t {
                break;
            }
            self.packets.pop_front();
            self.dropped_through = Some(self.dropped_through.map_or(last, |d| d.max(last)));
        }
    }

    /// The latest event time dropped so far (`None`: nothing dropped).
    pub fn dropped_through(&self) -> Option<i64> {
        self.dropped_through
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn packet(ts: &[i64]) -> EventBuffer {
        let mut b = EventBuffer::new();
        for &t in ts {
            b.push(1, 2, t, t % 2 == 0);
        }
        b
    }

    #[test]
    fn ranges_span_packets_and_whole_packets_are_dropped() {
        let mut w = EventWindow::default();
        w.push(packet(&[10, 11, 12]));
        w.push(packet(&[]));
        w.push(packet(&[12, 15, 20]));
        w.push(packet(&[21, 30]));
        let all = |w: &EventWindow| w.time_range(i64::MIN, i64::MAX).t;
        assert_eq!((all(&w).len(), w.first_t()), (8, Some(10)));
        assert_eq!(w.time_range(11, 21).t, vec![11, 12, 12, 15, 20]);
        assert_eq!(w.time_range(0, 100).t.len(), 8);
        assert!(w.time_range(31, 40).is_empty());
        assert_eq!(w.dropped_through(), None);
        w.drop_before(15);
        // [10, 11, 12] went; [12, 15, 20] straddles 15 and stays.
        assert_eq!(all(&w), vec![12, 15, 20, 21, 30]);
        assert_eq!(w.dropped_through(), Some(12));
        w.drop_before(31);
        assert!(all(&w).is_empty());
        assert_eq!(w.first_t(), None);
        assert_eq!(w.dropped_through(), Some(30));
    }
}
