//! The LiveMetrics decoder on any bytes: see `hil_common::wire::check_decoder`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| hil_common::wire::check_decoder::<hil_common::wire::LiveMetrics>(data));
