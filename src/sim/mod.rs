//! Simulation of the rig's sensors from rendered scenes; [`events`] turns luminance frames into
//! an event camera's output.
pub mod events;
