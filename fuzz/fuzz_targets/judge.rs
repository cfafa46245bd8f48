//! The pipeline, whole and by windows, robust and not, on arbitrary finite samples.
#![no_main]
use libfuzzer_sys::fuzz_target;
use magfit::nalgebra::Vector3;

fuzz_target!(|data: &[u8]| {
    let points: Vec<Vector3<f64>> = data
        .chunks_exact(24)
        .map(|c| Vector3::from_fn(|i, _| f64::from_le_bytes(c[8 * i..8 * i + 8].try_into().unwrap())))
        .filter(|v| v.iter().all(|x| x.is_finite() && x.abs() <= 1e15))
        .collect();
    if points.is_empty() {
        return;
    }
    let windows = magfit::Options { robust: false, window: Some(16), ..magfit::Options::default() };
    let j = magfit::calibrate(points.clone(), &windows);
    assert!((0.0..=1.0).contains(&j.judgement.coverage));
    let _ = magfit::calibrate(points, &magfit::Options::default());
});
