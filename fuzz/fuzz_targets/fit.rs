//! Every fit, plain and robust, on arbitrary finite samples: a calibration or an error.
#![no_main]
use libfuzzer_sys::fuzz_target;
use magfit::fit::robust::{fit_robust, RobustOptions};
use magfit::nalgebra::Vector3;
use magfit::{FitOptions, Model};

/// Samples from bytes: three f64 per sample, the non-finite and the absurd dropped (the
/// reader refuses them before any fit sees them).
pub fn samples(data: &[u8]) -> Vec<Vector3<f64>> {
    data.chunks_exact(24)
        .map(|c| Vector3::from_fn(|i, _| f64::from_le_bytes(c[8 * i..8 * i + 8].try_into().unwrap())))
        .filter(|v| v.iter().all(|x| x.is_finite() && x.abs() <= 1e15))
        .collect()
}

fuzz_target!(|data: &[u8]| {
    let Some((&flags, rest)) = data.split_first() else { return };
    let points = samples(rest);
    let model = [Model::Sphere, Model::Axis, Model::Ellipsoid, Model::Auto][usize::from(flags & 3)];
    let options = FitOptions {
        model,
        refine: flags & 4 == 0,
        field: (flags & 8 != 0).then_some(50.0),
        noise_correction: flags & 16 == 0,
    };
    if let Ok(f) = magfit::fit(&points, &options) {
        assert!(f.calibration.field > 0.0 && f.residual_rms.is_finite());
    }
    if let Ok(r) = fit_robust(&points, &options, &RobustOptions::default()) {
        assert_eq!(r.inliers.len(), points.len());
        assert!(r.fit.calibration.field > 0.0);
    }
});
