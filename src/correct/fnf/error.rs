//! Why a frame's events, timing or alignment cannot be used.
use evshutter_rig::Geometry;

use crate::correct::alignment::AlignmentError;

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FnfError {
    #[error("event columns differ in length: t {t}, x {x}, y {y}, on {on}")]
    EventColumns {
        t: usize,
        x: usize,
        y: usize,
        on: usize,
    },
    #[error("the event stream is empty: RS correction needs the events recorded during the frame")]
    NoEvents,
    #[error("events are not sorted by time: event {index} at {t} µs follows one at {previous} µs")]
    Unsorted { index: usize, t: i64, previous: i64 },
    #[error("event {index} at ({x}, {y}) lies outside the event sensor's {geometry}")]
    OutsideGeometry {
        index: usize,
        x: u16,
        y: u16,
        geometry: Geometry,
    },
    #[error("no event falls in the frame's time span [{start}, {end}] µs (the events cover [{first}, {last}] µs): wrong clock offset or wrong event window?")]
    NoOverlap {
        first: i64,
        last: i64,
        start: i64,
        end: i64,
    },
    #[error("t_ref {t_ref} µs lies outside the frame's window [{start}, {end}] µs (first row's exposure start to last row's exposure end)")]
    TrefOutside { t_ref: i64, start: i64, end: i64 },
    #[error("row timing has {timing} rows but the alignment's frame has {frame}")]
    HeightMismatch { timing: u32, frame: usize },
    #[error(transparent)]
    Alignment(#[from] AlignmentError),
}
