//! How the robust fit fares against faults with a known truth, beside the plain fit and
//! Magneto's d·σ rule: the table `magfit evaluate` prints.

use crate::magneto::sigma_rejection;
use crate::sim::{random_distortion, Coverage, Faults, Glitch, Random, Simulation};
use alloc::vec::Vec;
use magfit::fit::robust::{fit_robust, RobustOptions};
use magfit::fit::{fit, FitOptions};
use magfit::vector_error;

/// Magneto's threshold in standard deviations used for the comparison.
pub const MAGNETO_SIGMAS: f64 = 3.0;

/// One fault kind's row.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct RobustnessRow {
    /// The fault, as `magfit simulate` spells it.
    pub fault: &'static str,
    /// Recordings simulated.
    pub recordings: usize,
    /// Mean ε of the plain fit of the clean recording (the floor).
    pub clean: f64,
    /// Mean ε of the plain fit of the faulty one.
    pub plain: f64,
    /// Mean ε with Magneto's rule at [`MAGNETO_SIGMAS`].
    pub magneto: f64,
    /// Mean ε of magfit's robust fit.
    pub robust: f64,
    /// Of the samples the robust fit left out, the share that were bad.
    pub precision: f64,
    /// Of the bad samples, the share the robust fit left out.
    pub recall: f64,
}

/// The faults of the table.
pub fn fault_kinds() -> [(&'static str, Faults); 8] {
    [
        ("outliers 0.05", Faults { outliers: 0.05, ..Faults::default() }),
        ("outliers 0.2", Faults { outliers: 0.2, ..Faults::default() }),
        ("glitch zeros 0.02", Faults { glitch: Some((Glitch::Zeros, 0.02)), ..Faults::default() }),
        ("glitch stuck 0.05", Faults { glitch: Some((Glitch::Stuck, 0.05)), ..Faults::default() }),
        ("glitch overflow 0.01", Faults { glitch: Some((Glitch::Overflow, 0.01)), ..Faults::default() }),
        ("disturbance 1000:300:0.15", Faults { disturbance: Some((1000, 300, 0.15)), ..Faults::default() }),
        ("disturbance 1000:300:0.03", Faults { disturbance: Some((1000, 300, 0.03)), ..Faults::default() }),
        ("saturate (1 % of readings)", Faults { saturate: Some(f64::NAN), ..Faults::default() }),
    ]
}

/// The table over `recordings` simulated walks of 3000 samples at 1 % noise per kind.
pub fn robustness(recordings: usize, seed: u64) -> Vec<RobustnessRow> {
    fault_kinds().iter().map(|(name, faults)| row(name, faults, recordings, seed)).collect()
}

/// One row of [`robustness`].
pub fn row(name: &'static str, faults: &Faults, recordings: usize, seed: u64) -> RobustnessRow {
    let options = FitOptions::default();
    let (mut clean, mut plain, mut magneto, mut robust) = (0.0, 0.0, 0.0, 0.0);
    let (mut hits, mut dropped, mut bad_total) = (0usize, 0usize, 0usize);
    let mut n = 0;
    for k in 0..recordings as u64 {
        let s = seed.wrapping_mul(1000).wrapping_add(k);
        let mut sim = Simulation::new(Coverage::Walk, 3000, s);
        sim.parts = random_distortion(&mut Random::new(s ^ 0x5eed), sim.field);
        sim.noise = 0.01 * sim.field;
        let out = sim.run();
        let mut samples = out.samples.clone();
        let mut faults = *faults;
        if faults.saturate.is_some_and(f64::is_nan) {
            let mut v: Vec<f64> = samples.iter().flat_map(|h| [h.x.abs(), h.y.abs(), h.z.abs()]).collect();
            v.sort_by(f64::total_cmp);
            faults.saturate = Some(v[v.len() * 99 / 100]);
        }
        let bad = faults.apply(&mut samples, &out.distortion, &mut Random::new(s + 40));
        let (Ok(c), Ok(p), Ok((m, _)), Ok(r)) = (
            fit(&out.samples, &options),
            fit(&samples, &options),
            sigma_rejection(&samples, &options, MAGNETO_SIGMAS),
            fit_robust(&samples, &options, &RobustOptions::default()),
        ) else {
            continue;
        };
        n += 1;
        clean += vector_error(&c.calibration, &out.distortion);
        plain += vector_error(&p.calibration, &out.distortion);
        magneto += vector_error(&m.calibration, &out.distortion);
        robust += vector_error(&r.fit.calibration, &out.distortion);
        for (keep, b) in r.inliers.iter().zip(&bad) {
            hits += usize::from(!keep && *b);
            dropped += usize::from(!keep);
            bad_total += usize::from(*b);
        }
    }
    let mean = |x: f64| x / n.max(1) as f64;
    RobustnessRow {
        fault: name,
        recordings: n,
        clean: mean(clean),
        plain: mean(plain),
        magneto: mean(magneto),
        robust: mean(robust),
        precision: hits as f64 / dropped.max(1) as f64,
        recall: hits as f64 / bad_total.max(1) as f64,
    }
}
