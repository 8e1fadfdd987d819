//! Why a simulation step or a configuration was refused.

/// Errors of the event simulator; each names the field, pixel or time that is wrong.
#[derive(Debug, thiserror::Error)]
pub enum EventSimError {
    #[error("event simulator config: {field} = {value} is invalid: {reason}")]
    Config {
        field: &'static str,
        value: String,
        reason: &'static str,
    },
    #[error("event sensor size {width}x{height}: {reason}")]
    Geometry {
        width: usize,
        height: usize,
        reason: &'static str,
    },
    #[error(
        "frame at t = {t_us} µs is {got_width}x{got_height}, the event sensor is {width}x{height}"
    )]
    FrameSize {
        t_us: i64,
        width: usize,
        height: usize,
        got_width: usize,
        got_height: usize,
    },
    #[error("frame at t = {t_us} µs: pixel ({x}, {y}) is {value} (luminance must be finite)")]
    NonFinite {
        t_us: i64,
        x: usize,
        y: usize,
        value: f32,
    },
    #[error("frame time {t_us} µs is not after the previous frame time {previous_us} µs")]
    TimeNotIncreasing { t_us: i64, previous_us: i64 },
    #[error("frame time {t_us} µs: the step from {previous_us} µs overflows i64 microseconds")]
    TimeOverflow { t_us: i64, previous_us: i64 },
    #[error("advance at t = {t_us} µs before reset: the simulator has no reference frame yet")]
    NotReset { t_us: i64 },
    #[error("adaptive simulation: {field} = {value} is invalid: {reason}")]
    Adaptive {
        field: &'static str,
        value: String,
        reason: &'static str,
    },
    #[error("homography event → frame: {0}")]
    Homography(String),
    /// The message already holds the cause, so it is not also exposed as `source()` (the CLI
    /// would print it twice).
    #[error("rendering the frame at t = {t_us} µs failed: {cause}")]
    Render {
        t_us: i64,
        cause: Box<dyn std::error::Error + Send + Sync + 'static>,
    },
}
