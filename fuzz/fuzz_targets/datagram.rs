//! The live hand's datagram parser: a seq or nothing, never a panic.
#![no_main]

use fulcrum_sim::agent::live::parse_datagram;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = parse_datagram(data);
});
