/// One edge seen on an external trigger input of the event camera.
///
/// The time is on the event camera's clock, in absolute microseconds, exactly like CD events, so
/// a GS camera strobe wired into trigger-in gives exposure start/end on the event clock.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct TriggerEvent {
    /// Microseconds on the event clock.
    pub t: i64,
    /// Trigger input id (EVT 3.0 carries 4 bits, EVT 2.x and `.dat` carry 5 / 6 bits).
    pub channel: u8,
    /// `true` for a rising edge (value 1), `false` for a falling edge.
    pub rising: bool,
}
