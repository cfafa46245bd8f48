//! Proves that the magfit core builds and works without the standard library: this crate
//! is `#![no_std]` and depends on `magfit` with `default-features = false`. `.ci/run`
//! also checks that no crate in its dependency tree turns on a `std` feature.
#![no_std]
#![forbid(unsafe_code)]

extern crate alloc;

use alloc::vec::Vec;
use magfit::nalgebra::Vector3;
use magfit::{fit, Calibration, FitOptions};

/// Calibrate readings on a microcontroller-style path: fit, then apply to one sample.
pub fn calibrate(samples: &[Vector3<f64>], reading: &Vector3<f64>) -> Option<(Calibration, Vector3<f64>)> {
    let result = fit(samples, &FitOptions::default()).ok()?;
    Some((result.calibration, result.calibration.apply(reading)))
}

/// The whole pipeline without `std`: the robust fit, its judgement, the verdict.
pub fn accepts(samples: &[Vector3<f64>]) -> bool {
    let judged = magfit::calibrate(samples.to_vec(), &magfit::Options::default());
    judged.judgement.verdict == magfit::judge::Verdict::Accept
}

/// A test set of readings, built without `std`.
pub fn demo_samples() -> Vec<Vector3<f64>> {
    magfit::sphere_grid(300).iter().map(|u| u * 40.0 + Vector3::new(12.0, -7.0, 3.0)).collect()
}

/// The same with a little deterministic noise, as a real sensor reads.
pub fn noisy_samples() -> Vec<Vector3<f64>> {
    let noise = |i: usize| 0.15 * ((i * 7919 % 13) as f64 - 6.0) / 6.0;
    demo_samples()
        .iter()
        .enumerate()
        .map(|(i, h)| h + Vector3::new(noise(i), noise(i + 5), noise(i + 9)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fits_without_std() {
        let samples = demo_samples();
        let (cal, c) = calibrate(&samples, &Vector3::new(52.0, -7.0, 3.0)).unwrap();
        assert!((cal.offset - Vector3::new(12.0, -7.0, 3.0)).norm() < 1e-9);
        assert!((c - Vector3::new(40.0, 0.0, 0.0)).norm() < 1e-9);
        let noisy = noisy_samples();
        assert!(accepts(&noisy));
        let cap: Vec<_> = noisy.iter().copied().filter(|h| h.z > 23.0).collect();
        assert!(!accepts(&cap));
    }
}
