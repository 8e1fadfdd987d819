//! Picking one trigger channel out of a recording, with the checks every sync step needs.
//!
//! A recording interleaves all trigger inputs; each sync step works on one of them and relies on
//! its times being in order. Doing the selection and the checks in one place means every entry
//! point rejects bad input the same way, with the same error.
use crate::events::TriggerEvent;

use super::SyncError;

/// The edges of one channel, in input order.
///
/// Each edge keeps its polarity as recorded (`rising`); callers map polarity to meaning
/// (exposure start or end) themselves, because that depends on the wiring.
pub(crate) fn channel_edges(
    triggers: &[TriggerEvent],
    channel: u8,
) -> Result<Vec<TriggerEvent>, SyncError> {
    if triggers.is_empty() {
        return Err(SyncError::NoEdges);
    }
    let mut out: Vec<TriggerEvent> = Vec::new();
    for (index, e) in triggers.iter().enumerate() {
        if e.channel != channel {
            continue;
        }
        if let Some(prev) = out.last() {
            if e.t < prev.t {
                return Err(SyncError::Unsorted {
                    channel,
                    index,
                    prev_t: prev.t,
                    t: e.t,
                });
            }
        }
        out.push(*e);
    }
    if out.is_empty() {
        let mut present: Vec<u8> = triggers.iter().map(|e| e.channel).collect();
        present.sort_unstable();
        present.dedup();
        return Err(SyncError::NoEdgesOnChannel { channel, present });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ev(t: i64, channel: u8, rising: bool) -> TriggerEvent {
        TriggerEvent { t, channel, rising }
    }

    #[test]
    fn selects_one_channel_in_order() {
        let all = [ev(1, 0, true), ev(2, 1, true), ev(3, 0, false)];
        let got = channel_edges(&all, 0).unwrap();
        assert_eq!(got, vec![ev(1, 0, true), ev(3, 0, false)]);
    }

    #[test]
    fn empty_other_channel_and_unsorted_are_errors() {
        assert_eq!(channel_edges(&[], 0), Err(SyncError::NoEdges));
        assert_eq!(
            channel_edges(&[ev(1, 3, true), ev(2, 1, false)], 0),
            Err(SyncError::NoEdgesOnChannel {
                channel: 0,
                present: vec![1, 3]
            })
        );
        // Another channel may interleave freely; only this channel's order matters.
        let all = [ev(10, 0, true), ev(5, 1, true), ev(9, 0, false)];
        assert_eq!(
            channel_edges(&all, 0),
            Err(SyncError::Unsorted {
                channel: 0,
                index: 2,
                prev_t: 10,
                t: 9
            })
        );
    }
}
