//! The one error type of trigger sync.
//!
//! Every variant names what was wrong and the values that made it wrong, so a caller can print it
//! as is: sync runs on recordings that took hours to make, and "fit failed" alone would send the
//! user into the data by hand.

/// Why trigger sync could not produce a result.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SyncError {
    /// The trigger stream is empty.
    #[error("no trigger events at all")]
    NoEdges,
    /// There are trigger events, but none on the channel asked for.
    #[error("no trigger events on channel {channel} (channels present: {present:?})")]
    NoEdgesOnChannel {
        /// The channel asked for.
        channel: u8,
        /// The channels that do have events, ascending.
        present: Vec<u8>,
    },
    /// Times on the channel go backwards, so the stream was merged or decoded wrongly.
    #[error(
        "trigger events on channel {channel} are not sorted by time: input event {index} at {t} µs \
         comes after {prev_t} µs"
    )]
    Unsorted {
        /// The channel being read.
        channel: u8,
        /// Index of the offending event in the input slice.
        index: usize,
        /// Time of the previous event of the channel.
        prev_t: i64,
        /// Time of the offending event.
        t: i64,
    },
    /// No rising edge is directly followed by a falling edge, so the exposure length (needed to
    /// fill lost edges and to tell duplicates apart) cannot be measured.
    #[error(
        "channel {channel}: none of its {edges} edge(s) forms a rising→falling pair, so the \
         exposure length is unknown"
    )]
    NoExposurePair {
        /// The channel being read.
        channel: u8,
        /// Edges on the channel after removing exact duplicates.
        edges: usize,
    },
    /// Too few items to estimate what was asked.
    #[error("need at least {needed} {what}, got {got}")]
    TooFew {
        /// What was counted (e.g. "frames", "rising edges").
        what: &'static str,
        /// The minimum.
        needed: usize,
        /// What the input had.
        got: usize,
    },
    /// Frames must come with strictly increasing ids and device times.
    #[error(
        "frames out of order: frame {index} (id {id}, device t {device_t} µs) follows id {prev_id} \
         at {prev_device_t} µs; ids and device times must both strictly increase"
    )]
    FramesUnordered {
        /// Index of the offending frame in the input slice.
        index: usize,
        /// Its frame id.
        id: u64,
        /// Its device time.
        device_t: i64,
        /// The previous frame's id.
        prev_id: u64,
        /// The previous frame's device time.
        prev_device_t: i64,
    },
    /// Frame ids jump far more than the device times allow: a corrupt id counter, not drops.
    #[error(
        "frame {index}: id jumps from {prev_id} to {id} over only {device_gap_us} µs of device \
         time (typical frame period {device_period_us:.1} µs)"
    )]
    FrameIdJump {
        /// Index of the frame after the jump in the input slice.
        index: usize,
        /// Id before the jump.
        prev_id: u64,
        /// Id after the jump.
        id: u64,
        /// Device time between the two frames, µs.
        device_gap_us: i64,
        /// Median device time per id step, µs.
        device_period_us: f64,
    },
    /// The frames or windows span more exposures than index alignment accepts.
    #[error(
        "{what} span {span} exposures, more than the {limit} that index alignment accepts; the \
         ids or the window spacing are inconsistent"
    )]
    IndexSpanTooLarge {
        /// "frame ids" or "window starts".
        what: &'static str,
        /// The span, in exposures.
        span: i64,
        /// The limit.
        limit: i64,
    },
    /// Several alignments of frames to windows fit the data equally well (e.g. a perfectly regular
    /// stream that has more windows than frames); an offset hint is needed to choose.
    #[error(
        "frame↔window alignment is ambiguous: {candidates} alignments each match {matches} frames \
         (implied offsets event−device: {offsets_us:?} µs); pass an offset hint"
    )]
    AmbiguousAlignment {
        /// How many frames each of the tied alignments matches.
        matches: usize,
        /// How many alignments tie.
        candidates: usize,
        /// The coarse offset event_t − device_t that each tied alignment implies (at most 8).
        offsets_us: Vec<i64>,
    },
    /// The clock fit has no spread to work with (all samples at one device time, or every sample
    /// rejected as an outlier).
    #[error("clock fit is degenerate: {reason}")]
    DegenerateFit {
        /// What went wrong.
        reason: &'static str,
    },
    /// A configuration value is out of range.
    #[error("invalid config: {field} = {value}: {reason}")]
    InvalidConfig {
        /// The field name.
        field: &'static str,
        /// Its value, printed.
        value: String,
        /// What the value must be.
        reason: &'static str,
    },
}

impl SyncError {
    pub(crate) fn config(field: &'static str, value: impl ToString, reason: &'static str) -> Self {
        Self::InvalidConfig {
            field,
            value: value.to_string(),
            reason,
        }
    }
}
