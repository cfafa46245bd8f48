//! The calibration JSON that `magfit apply` reads: accepted only when usable.
#![no_main]
use libfuzzer_sys::fuzz_target;
use magfit::nalgebra::Vector3;

fuzz_target!(|data: &[u8]| {
    if let Ok(c) = serde_json::from_slice::<magfit::Calibration>(data) {
        assert!(c.field > 0.0 && c.field.is_finite());
        let out = c.apply(&Vector3::new(1.0, -2.0, 3.0));
        assert!(out.iter().all(|v| !v.is_nan()));
    }
});
