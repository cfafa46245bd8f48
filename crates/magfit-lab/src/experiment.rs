//! The paper's experiment (Gao et al. 2015, section 4), on simulated data with a known
//! truth: 3000 samples of a hand rotation split into 15 groups of 200; each group is
//! fitted alone and its calibration judged against all 3000 samples.
//!
//! Groups 1 and 9 (1-based) are narrow, as in the paper: the hand nearly stops, so their
//! data span a small patch of the sphere.

use crate::sim::{random_distortion, walk, Random, Simulation};
use alloc::vec::Vec;
use magfit::fit::{fit, FitOptions};
use magfit::judge::{JudgeOptions, Judgement};
use magfit::{vector_error, Distortion};
use nalgebra::Vector3;

/// Samples in the experiment.
pub const SAMPLES: usize = 3000;
/// Samples per group.
pub const GROUP: usize = 200;
/// The narrow groups, 1-based, as in the paper's Fig. 5.
pub const NARROW: [usize; 2] = [1, 9];
/// The paper's label threshold on the eq. 5 MSE (|H| = 1).
pub const MSE_LIMIT: f64 = 0.02;
/// Angular rate (σ per axis, rad/s) of a hand turning the sensor briskly through every
/// orientation, as a calibration asks, and of the narrow groups where it nearly stops.
const BRISK_RATE: f64 = 3.0;
const NARROW_RATE: f64 = 0.15;

/// One group's row of the experiment.
#[derive(Debug, Clone, PartialEq)]
pub struct Group {
    /// 1-based group number.
    pub number: usize,
    /// The judgement of the group's 200 samples.
    pub judgement: Judgement,
    /// The paper's actual error: eq. 5 MSE of the group's calibration over all 3000
    /// samples with |H| = 1 (`None` when the group cannot be fitted).
    pub mse: Option<f64>,
    /// Full-sphere vector error ε of the group's calibration.
    pub epsilon: Option<f64>,
    /// The paper's label: reasonable (`true`) when `mse < 0.02`.
    pub label: bool,
}

/// The whole experiment.
#[derive(Debug, Clone, PartialEq)]
pub struct Experiment {
    /// The seed it was run with.
    pub seed: u64,
    /// The true distortion.
    pub distortion: Distortion,
    /// All samples.
    pub samples: Vec<Vector3<f64>>,
    /// The 15 groups.
    pub groups: Vec<Group>,
}

/// Run the experiment for a seed.
///
/// ```
/// use magfit::judge::JudgeOptions;
/// use magfit_lab::experiment::experiment;
///
/// let e = experiment(1, &JudgeOptions::default());
/// let unreasonable: Vec<usize> = e.groups.iter().filter(|g| !g.label).map(|g| g.number).collect();
/// assert_eq!(unreasonable, [1, 9]);
/// ```
pub fn experiment(seed: u64, options: &JudgeOptions) -> Experiment {
    let mut rng = Random::new(seed);
    let mut sim = Simulation::new(crate::sim::Coverage::Walk, SAMPLES, seed);
    sim.parts = random_distortion(&mut rng, sim.field);
    sim.noise = 0.01 * sim.field;
    let rates: Vec<f64> = (0..SAMPLES)
        .map(|i| if NARROW.contains(&(i / GROUP + 1)) { NARROW_RATE } else { BRISK_RATE })
        .collect();
    let directions = walk(&mut rng, &rates, sim.inclination_deg);
    let out = sim.observe(&mut rng, directions);
    // The paper judges each group on its own: no whole-file reference, but the known
    // field strength is what normalises Y and Z for every group alike.
    let options = JudgeOptions { field: options.field.or(Some(sim.field)), ..*options };
    let judge_alone = magfit::Options { judge: options, robust: false, ..magfit::Options::default() };
    let windows =
        magfit::pipeline::window_ranges(out.samples.len(), GROUP).into_iter().map(|(start, end)| {
            let mut j = magfit::calibrate(out.samples[start..end].to_vec(), &judge_alone).judgement;
            (j.start, j.end) = (start, end);
            j
        });
    let groups = windows
        .enumerate()
        .map(|(k, judgement)| {
            let own = fit(&out.samples[judgement.start..judgement.end], &FitOptions::default()).ok();
            let mse = own.as_ref().map(|f| {
                let c = &f.calibration;
                out.samples.iter().map(|h| c.apply(h).norm() / c.field - 1.0).map(|r| r * r).sum::<f64>()
                    / SAMPLES as f64
            });
            let epsilon = own.as_ref().map(|f| vector_error(&f.calibration, &out.distortion));
            let label = mse.is_some_and(|m| m < MSE_LIMIT);
            Group { number: k + 1, judgement, mse, epsilon, label }
        })
        .collect();
    Experiment { seed, distortion: out.distortion, samples: out.samples, groups }
}

#[cfg(test)]
mod tests {
    use super::*;
    use magfit::judge::Verdict;

    #[test]
    fn the_narrow_groups_are_the_unreasonable_ones_and_are_flagged() {
        // The paper's label is MSE < 0.02, an RMS field error of √0.02 ≈ 14 %: judges that
        // predict ε flag a group at that level.
        let paper_limit = libm::sqrt(MSE_LIMIT);
        for seed in 1..=3 {
            let e = experiment(seed, &JudgeOptions::default());
            assert_eq!(e.groups.len(), 15);
            for g in &e.groups {
                let narrow = NARROW.contains(&g.number);
                let j = &g.judgement;
                assert_eq!(g.label, !narrow, "seed {seed} group {}: mse {:?}", g.number, g.mse);
                assert_eq!(j.fuzzy_error > paper_limit, narrow, "seed {seed} group {}", g.number);
                assert_eq!(
                    j.predicted_error.is_none_or(|p| p > paper_limit),
                    narrow,
                    "seed {seed} group {}",
                    g.number
                );
                if narrow {
                    assert_eq!(j.verdict, Verdict::Reject);
                }
                if j.verdict == Verdict::Accept {
                    let eps = g.epsilon.unwrap();
                    assert!(eps < 0.02, "seed {seed} group {} accepted with ε = {eps}", g.number);
                }
            }
        }
    }

    #[test]
    fn deterministic_for_a_seed() {
        let a = experiment(4, &JudgeOptions::default());
        let b = experiment(4, &JudgeOptions::default());
        assert_eq!(a.samples, b.samples);
        assert_eq!(
            a.groups.iter().map(|g| g.mse).collect::<Vec<_>>(),
            b.groups.iter().map(|g| g.mse).collect::<Vec<_>>()
        );
    }
}
