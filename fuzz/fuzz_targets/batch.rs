#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| shadercore_fuzz::batch(data));
