//! EVT 2.0 decoder: split invariance, monotonic time, geometry and counters on any input.
#![no_main]

use evshutter_fuzz::{check, Codec};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| check(Codec::Evt2, data));
