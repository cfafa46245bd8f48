//! The compass's deviation against a known heading: the classic deviation curve of a
//! compass swing,
//!
//! `δ(ψ) = A + B·sin ψ + C·cos ψ + D·sin 2ψ + E·cos 2ψ`
//!
//! with `ψ` the compass's heading and `δ` what is added to it to give the reference's
//! (degrees). `A` is the compass's yaw on the vehicle; `B`, `C` what is left of the hard
//! iron; `D`, `E` of the soft iron. Fitted by linear least squares over the pairs, each
//! difference wrapped into −180…180° first.

use super::wrap_deg;
use crate::math::{cos, sin, sqrt};
use crate::Error;
use alloc::vec::Vec;
use nalgebra::{SMatrix, SVector};

/// Pairs needed at least.
pub const MIN_PAIRS: usize = 10;

/// The pairs must reach every sector of this many degrees: the twice-a-turn terms need
/// the intercardinal headings as well as the cardinal ones.
const SECTOR_DEG: f64 = 45.0;

/// A fitted deviation curve.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Deviation {
    /// A, B, C, D, E, degrees.
    pub coefficients: [f64; 5],
    /// RMS of the reference against the corrected compass, degrees.
    pub residual_rms_deg: f64,
    /// RMS of the reference against the compass before the curve, degrees (after the
    /// constant `A` alone would be smaller; this is the raw figure).
    pub before_rms_deg: f64,
    /// Pairs fitted.
    pub pairs: usize,
}

impl Deviation {
    /// The deviation at compass heading `psi_deg`, degrees.
    pub fn at(&self, psi_deg: f64) -> f64 {
        let p = psi_deg.to_radians();
        let [a, b, c, d, e] = self.coefficients;
        a + b * sin(p) + c * cos(p) + d * sin(2.0 * p) + e * cos(2.0 * p)
    }

    /// The corrected heading, 0–360°.
    pub fn corrected(&self, psi_deg: f64) -> f64 {
        let h = (psi_deg + self.at(psi_deg)) % 360.0;
        if h < 0.0 {
            h + 360.0
        } else {
            h
        }
    }
}

/// The deviation curve of `compass_deg` against `reference_deg` (pairs; `NaN` in either is
/// left out).
pub fn fit_deviation(compass_deg: &[f64], reference_deg: &[f64]) -> Result<Deviation, Error> {
    let pairs: Vec<(f64, f64)> = compass_deg
        .iter()
        .zip(reference_deg)
        .filter(|(c, r)| c.is_finite() && r.is_finite())
        .map(|(&c, &r)| (c, wrap_deg(r - c)))
        .collect();
    let mut sectors = [false; 8];
    for (c, _) in &pairs {
        let q = (((c % 360.0) + 360.0) % 360.0 / SECTOR_DEG) as usize;
        sectors[q.min(7)] = true;
    }
    if pairs.len() < MIN_PAIRS || sectors.iter().any(|q| !q) {
        return Err(Error::TooFewHeadings { pairs: pairs.len() });
    }
    let row = |c: f64| {
        let p = c.to_radians();
        SVector::<f64, 5>::new(1.0, sin(p), cos(p), sin(2.0 * p), cos(2.0 * p))
    };
    // The differences' circular mean first, so that a yaw near 180° does not wrap apart.
    let (s, co) =
        pairs.iter().fold((0.0, 0.0), |(s, c), (_, d)| (s + sin(d.to_radians()), c + cos(d.to_radians())));
    let mean = libm::atan2(s, co).to_degrees();
    let mut ata = SMatrix::<f64, 5, 5>::zeros();
    let mut atb = SVector::<f64, 5>::zeros();
    for &(c, d) in &pairs {
        let r = row(c);
        ata += r * r.transpose();
        atb += r * wrap_deg(d - mean);
    }
    let mut k = ata.cholesky().ok_or(Error::TooFewHeadings { pairs: pairs.len() })?.solve(&atb);
    k[0] += mean;
    let coefficients = [k[0], k[1], k[2], k[3], k[4]];
    let n = pairs.len() as f64;
    let curve = Deviation { coefficients, residual_rms_deg: 0.0, before_rms_deg: 0.0, pairs: pairs.len() };
    let residual = sqrt(
        pairs
            .iter()
            .map(|&(c, d)| {
                let r = wrap_deg(d - curve.at(c));
                r * r
            })
            .sum::<f64>()
            / n,
    );
    let before = sqrt(pairs.iter().map(|&(_, d)| d * d).sum::<f64>() / n);
    Ok(Deviation { residual_rms_deg: residual, before_rms_deg: before, ..curve })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_known_curve_comes_back() {
        let truth = [175.0, 3.0, -2.0, 1.5, 0.5];
        let curve = Deviation { coefficients: truth, residual_rms_deg: 0.0, before_rms_deg: 0.0, pairs: 0 };
        let compass: Vec<f64> = (0..200).map(|k| k as f64 * 1.8).collect();
        // The reference, with ±0.5° of noise from a fixed sequence.
        let reference: Vec<f64> =
            compass.iter().enumerate().map(|(k, &c)| c + curve.at(c) + 0.5 * sin(k as f64 * 2.7)).collect();
        let fit = fit_deviation(&compass, &reference).unwrap();
        for (got, want) in fit.coefficients.iter().zip(truth) {
            assert!((got - want).abs() < 0.15, "{:?}", fit.coefficients);
        }
        assert!(fit.residual_rms_deg < 0.4 && fit.before_rms_deg > 170.0, "{fit:?}");
        assert!((fit.corrected(10.0) - (10.0 + curve.at(10.0)) % 360.0).abs() < 0.2);
    }

    #[test]
    fn headings_in_one_half_are_too_few() {
        let compass: Vec<f64> = (0..50).map(|k| k as f64 * 3.0).collect();
        assert!(matches!(fit_deviation(&compass, &compass), Err(Error::TooFewHeadings { pairs: 50 })));
    }
}
