//! The judgement, whole and by windows, on arbitrary finite samples.
#![no_main]
use libfuzzer_sys::fuzz_target;
use magfit::fit::robust::{fit_robust, RobustOptions};
use magfit::judge::{judge, judge_robust, judge_windows, JudgeOptions};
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
    let options = JudgeOptions::default();
    let j = judge(&points, &options);
    assert!((0.0..=1.0).contains(&j.coverage));
    let robust = fit_robust(&points, &Default::default(), &RobustOptions::default());
    let _ = judge_robust(&points, robust, &options);
    let _ = judge_windows(&points, 16, None, &options);
});
