//! What a clipped axis leaves to extrapolation.
//!
//! A sensor whose range is too small pins an axis at a limit, and the robust fit leaves
//! those readings out ([`crate::faults`]): the directions past the limit are missing. The
//! statistical prediction counts what the remaining samples constrain, but on a real
//! recording the residual is not only noise (the field differs from place to place, the
//! model is not exact) and the least-squares compromise moves with the directions it is
//! given. On BROAD's trials with an axis clipped at its 80th–95th percentile, fits 1–3 %
//! off their unclipped fit were predicted at 0.7–1.0 %.
//!
//! The estimate: clip once more, [`STEP`] of the axis's fitted range further in (the
//! samples the calibration puts within that band of the limit are left out), fit again,
//! and take the change ε of the fit as the first step of a bias that grows with the range
//! cut off. Extrapolated linearly to the range beyond the limit (from the limit to the
//! fitted ellipsoid's extent along the axis), `e = ε_denoised · beyond / step`, where the
//! part of ε the smaller sample set's noise explains is taken out first:
//! `ε_denoised² = ε² − (p_lowered² − p²)`, with `p` the statistical predictions (their
//! independent and consecutive parts) of the two fits. The judgement adds `e` to the
//! prediction in quadrature, as it adds a smaller model's lack of fit.
use super::fisher::Prediction;
use crate::faults::{Fault, FaultKind};
use crate::fit::{fit, FitOptions, FitResult};
use crate::math::sqrt;
use nalgebra::Vector3;

/// The further clip, a share of the axis's fitted range (twice the ellipsoid's half-extent
/// along it).
pub const STEP: f64 = 0.05;

/// The further-clipped fit needs at least this share of the judged samples. A recording
/// often lingers beside the clip (BROAD's trial 02 with y clipped at its 80th percentile
/// keeps half its samples), and the noise's share is taken out, so this only keeps the
/// estimate from resting on a remnant.
const MIN_KEPT: f64 = 0.2;

/// The extrapolation past the clipped axes (fractions of the field, like ε).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ClipExtrapolation {
    /// The axis whose clip cuts off the most of its range (0 = x, 1 = y, 2 = z).
    pub axis: usize,
    /// The share of that axis's fitted range beyond its clip.
    pub beyond: f64,
    /// ε between the fit and the fit clipped [`STEP`] further in, on every clipped axis.
    pub moved: f64,
    /// What is added to the prediction: `moved` less the noise's share, times
    /// `beyond / STEP`.
    pub error: f64,
}

/// The extrapolation of `fitted` (the fit of `samples`, the readings at and beside the
/// clips already left out) past the clipped axes `faults` name, or `None` when no axis
/// is clipped or the estimate cannot be made.
pub fn extrapolation(
    samples: &[Vector3<f64>],
    fitted: &FitResult,
    faults: &[Fault],
    field: Option<f64>,
) -> Option<ClipExtrapolation> {
    let cal = fitted.calibration;
    let w = cal.matrix.try_inverse()?;
    // Per clipped limit: the axis, the limit, which side, and the half-extent there.
    let mut bands = alloc::vec::Vec::new();
    let mut widest = None::<(usize, f64)>;
    for f in faults.iter().filter(|f| f.kind == FaultKind::Saturated) {
        let Some(a) = f.axis else { continue };
        let half = cal.field * w.row(a).norm();
        if !(half > 0.0) {
            continue;
        }
        for &limit in &f.limits {
            let high = limit > cal.offset[a];
            let beyond = if high { cal.offset[a] + half - limit } else { limit - (cal.offset[a] - half) };
            let share = (beyond / (2.0 * half)).max(0.0);
            bands.push((a, limit, high, STEP * 2.0 * half));
            if widest.is_none_or(|(_, s)| share > s) {
                widest = Some((a, share));
            }
        }
    }
    let (axis, beyond) = widest?;
    let kept: alloc::vec::Vec<Vector3<f64>> = samples
        .iter()
        .filter(|s| {
            bands
                .iter()
                .all(|&(a, limit, high, step)| if high { s[a] < limit - step } else { s[a] > limit + step })
        })
        .copied()
        .collect();
    if (kept.len() as f64) < MIN_KEPT * samples.len() as f64 || kept.len() == samples.len() {
        return None;
    }
    let lowered = fit(&kept, &FitOptions { field, ..FitOptions::default() }).ok()?;
    let moved = crate::vector_error(&lowered.calibration, &crate::Distortion::undone_by(&cal));
    let noise = |f: &FitResult| f.information.and_then(|i| i.predict(None)).map(|p: Prediction| p.error);
    let (p, p_lowered) = (noise(fitted)?, noise(&lowered)?);
    let denoised = sqrt((moved * moved - (p_lowered * p_lowered - p * p).max(0.0)).max(0.0));
    let error = denoised * beyond / STEP;
    (moved.is_finite() && error.is_finite()).then_some(ClipExtrapolation { axis, beyond, moved, error })
}
