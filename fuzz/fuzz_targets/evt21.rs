//! EVT 2.1 decoder (both byte orders, chosen by the first input byte): split invariance,
//! monotonic time, geometry and counters on any input.
#![no_main]

use evshutter_fuzz::{check, Codec};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| check(Codec::Evt21, data));
