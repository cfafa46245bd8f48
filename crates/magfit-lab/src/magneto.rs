//! Magneto's outlier rule (Magneto 1.2/1.4, the calibration program many hobbyists use),
//! for comparison with magfit's robust fit in `magfit evaluate`'s robustness table.

use magfit::{fit, Error, FitOptions, FitResult};
use nalgebra::Vector3;

/// Magneto's outlier rule, for comparison: fit every sample, leave out those whose
/// calibrated magnitude departs from the field by more than `d` standard deviations of
/// that departure, and fit the rest once more. Returns the refit and the samples it used.
pub fn sigma_rejection(
    samples: &[Vector3<f64>],
    options: &FitOptions,
    d: f64,
) -> Result<(FitResult, Vec<bool>), Error> {
    let first = fit(samples, options)?;
    let r: Vec<f64> =
        samples.iter().map(|h| first.calibration.apply(h).norm() / first.calibration.field - 1.0).collect();
    let mean = r.iter().sum::<f64>() / r.len() as f64;
    let sd = libm::sqrt(r.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / r.len() as f64);
    let keep: Vec<bool> = r.iter().map(|x| (x - mean).abs() <= d * sd).collect();
    let kept: Vec<Vector3<f64>> = samples.iter().zip(&keep).filter(|(_, &k)| k).map(|(s, _)| *s).collect();
    Ok((fit(&kept, options)?, keep))
}
