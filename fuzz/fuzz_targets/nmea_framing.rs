#![no_main]
// Being written: see the owning crate.
libfuzzer_sys::fuzz_target!(|_data: &[u8]| {});
