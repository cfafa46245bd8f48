//! How well each judge predicts the real error, on simulated windows with a known truth.
//!
//! Windows span the whole range of coverage (full, walk, caps of 30–150°, bands, one to
//! three circles, planes), sizes 100–1000, noise 0.3–2 % of the field and random
//! distortions. Each is labelled bad when the actual ε of magfit's fit exceeds
//! `max_error`; each judge is scored by the area under its ROC curve (how well its
//! prediction separates bad from good) and by the Spearman rank correlation between its
//! prediction and the actual ε. Windows the fit refuses outright (planes, mostly) are
//! counted apart: every judge rejects those, and including them would flatter them all.

use crate::sim::{random_distortion, Coverage, Random, Realism, Simulation};
use alloc::string::String;
use alloc::vec::Vec;
use magfit::judge::{JudgeOptions, Verdict};
use magfit::{vector_error, Distortion};
use nalgebra::Vector3;

/// One simulated window.
#[derive(Debug, Clone)]
pub struct Window {
    /// Raw readings.
    pub samples: Vec<Vector3<f64>>,
    /// The truth.
    pub distortion: Distortion,
    /// How it was made, e.g. `cap:60`.
    pub coverage: String,
    /// Noise σ as a fraction of the field.
    pub noise: f64,
    /// The true field directions in the sensor frame, one per sample.
    pub directions: Vec<Vector3<f64>>,
    /// The readings before noise (with any misfit and drift); empty for real windows.
    pub clean: Vec<Vector3<f64>>,
    /// What the residual holds besides white noise.
    pub realism: Realism,
}

/// What the simulated windows' residuals are.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Residuals {
    /// White Gaussian noise.
    White,
    /// Correlated noise, a non-ellipsoidal distortion, drift and quantisation, each drawn
    /// at random per window ([`Realism::random`]).
    Realistic,
    /// Every other window realistic.
    Mixed,
}

/// The windows of an evaluation with white noise (deterministic for a seed).
pub fn simulated_windows(count: usize, seed: u64) -> Vec<Window> {
    simulated_windows_with(count, seed, Residuals::White)
}

/// The windows of an evaluation (deterministic for a seed; the white-noise windows are
/// the same whatever `residuals` says of the others).
pub fn simulated_windows_with(count: usize, seed: u64, residuals: Residuals) -> Vec<Window> {
    let mut rng = Random::new(seed);
    (0..count)
        .map(|i| {
            let pick = rng.uniform();
            let coverage = if pick < 0.15 {
                Coverage::Full
            } else if pick < 0.40 {
                Coverage::Walk
            } else if pick < 0.65 {
                Coverage::Cap(libm::round(rng.range(30.0, 150.0)))
            } else if pick < 0.78 {
                Coverage::Band(libm::round(rng.range(20.0, 120.0)))
            } else if pick < 0.95 {
                Coverage::Circles(1 + (rng.uniform() * 3.0) as usize)
            } else {
                Coverage::Plane
            };
            let n = rng.range(100.0, 1000.0) as usize;
            let noise = [0.003, 0.01, 0.02][(rng.uniform() * 3.0) as usize % 3];
            let mut sim = Simulation::new(coverage, n, seed.wrapping_mul(1_000_003).wrapping_add(i as u64));
            sim.parts = random_distortion(&mut rng, sim.field);
            sim.noise = noise * sim.field;
            sim.inclination_deg = rng.range(-70.0, 70.0);
            let realistic = match residuals {
                Residuals::White => false,
                Residuals::Realistic => true,
                Residuals::Mixed => i % 2 == 1,
            };
            if realistic {
                // A stream of its own, so that the white windows stay those of the seed.
                let mut r = Random::new(seed ^ 0x7265_616c ^ (i as u64).wrapping_mul(0x9e37_79b9));
                sim.realism = Realism::random(&mut r, sim.field);
            }
            let out = sim.run();
            Window {
                samples: out.samples,
                distortion: out.distortion,
                coverage: name(coverage),
                noise,
                directions: out.directions,
                clean: out.clean,
                realism: sim.realism,
            }
        })
        .collect()
}

/// Windows carved from a real recording, against `truth`, the calibration of the whole
/// recording (its robust fit): consecutive stretches of 100–1000 samples as the hand moved
/// (half of them), and caps (30–150°) and bands (20–120°) of the directions `truth` gives
/// the samples, subsampled to 100–1000 in their order in time. Each window keeps the
/// samples' order, so that what is correlated in time stays so. `noise` is the whole
/// recording's RMS residual; `directions` are the samples' directions under `truth`.
/// Deterministic for a seed; fewer than `count` when the recording is too short to carve.
pub fn real_windows(
    samples: &[Vector3<f64>],
    truth: &magfit::Calibration,
    count: usize,
    seed: u64,
) -> Vec<Window> {
    const MIN: usize = 100;
    const MAX: usize = 1000;
    let mut rng = Random::new(seed);
    let directions: Vec<Vector3<f64>> = samples.iter().map(|h| truth.apply(h).normalize()).collect();
    let residual = libm::sqrt(
        samples.iter().map(|h| truth.apply(h).norm() / truth.field - 1.0).map(|r| r * r).sum::<f64>()
            / samples.len() as f64,
    );
    let distortion = Distortion::undone_by(truth);
    let window = |picked: Vec<usize>, coverage: String| Window {
        samples: picked.iter().map(|&i| samples[i]).collect(),
        distortion,
        coverage,
        noise: residual,
        directions: picked.iter().map(|&i| directions[i]).collect(),
        clean: Vec::new(),
        realism: Realism::default(),
    };
    let mut windows = Vec::with_capacity(count);
    let mut attempts = 0;
    while windows.len() < count && attempts < 20 * count {
        attempts += 1;
        let pick = rng.uniform();
        // At most half the recording: a window is a part of it, not its truth again.
        let n = (rng.range(MIN as f64, MAX as f64 + 1.0) as usize).min(samples.len() / 2);
        if n < MIN {
            break;
        }
        if pick < 0.5 {
            let start = (rng.uniform() * (samples.len() - n + 1) as f64) as usize;
            windows.push(window((start..start + n).collect(), "stretch".into()));
            continue;
        }
        let axis = rng.direction();
        let (inside, coverage): (Vec<usize>, String) = if pick < 0.75 {
            let half_angle = libm::round(rng.range(30.0, 150.0));
            let zmin = libm::cos(half_angle.to_radians());
            (
                (0..samples.len()).filter(|&i| directions[i].dot(&axis) >= zmin).collect(),
                alloc::format!("cap:{half_angle}"),
            )
        } else {
            let width = libm::round(rng.range(20.0, 120.0));
            let h = libm::sin((width / 2.0).to_radians());
            (
                (0..samples.len()).filter(|&i| directions[i].dot(&axis).abs() <= h).collect(),
                alloc::format!("band:{width}"),
            )
        };
        if inside.len() < MIN {
            continue;
        }
        windows.push(window(subsample(&mut rng, &inside, n), coverage));
    }
    windows
}

/// `n` of `from` chosen at random, in their original order (all of them when fewer).
fn subsample(rng: &mut Random, from: &[usize], n: usize) -> Vec<usize> {
    if from.len() <= n {
        return from.to_vec();
    }
    // Selection sampling (Knuth's algorithm S): one pass, order kept.
    let mut picked = Vec::with_capacity(n);
    for (seen, &i) in from.iter().enumerate() {
        let left = from.len() - seen;
        let needed = n - picked.len();
        if rng.uniform() * (left as f64) < needed as f64 {
            picked.push(i);
        }
    }
    picked
}

fn name(c: Coverage) -> String {
    match c {
        Coverage::Full => "full".into(),
        Coverage::Walk => "walk".into(),
        Coverage::Cap(d) => alloc::format!("cap:{d}"),
        Coverage::Band(d) => alloc::format!("band:{d}"),
        Coverage::Circles(k) => alloc::format!("circles:{k}"),
        Coverage::Plane => "plane".into(),
    }
}

/// What each judge said about a window, and the truth.
#[derive(Debug, Clone, PartialEq)]
pub struct Scored {
    /// Actual ε of magfit's fit; `None` when the fit refused the data.
    pub actual: Option<f64>,
    /// The oracle's `P(ε > max_error)`, when computed (see [`oracle`]).
    pub oracle: Option<f64>,
    /// The paper's fuzzy prediction.
    pub fuzzy: f64,
    /// The information-based prediction (`INFINITY` when undetermined).
    pub predicted: f64,
    /// Its part that takes the residuals as independent (`INFINITY` when undetermined).
    pub independent: f64,
    /// Coverage of the equal-area cells.
    pub coverage: f64,
    /// Whether the fit's geometric refinement ran away (a reject reason of its own).
    pub runaway: bool,
    /// RMS residual of the fit.
    pub residual: f64,
    /// Normalised X, Y, Z.
    pub indices: [f64; 3],
    /// Whether magfit's verdict accepted the window.
    pub accepted: bool,
}

/// Judge one window and measure its actual error.
pub fn score(window: &Window, options: &JudgeOptions) -> Scored {
    let options = magfit::Options { judge: *options, robust: false, ..magfit::Options::default() };
    let j = magfit::calibrate(window.samples.clone(), &options).judgement;
    let (actual, residual) = match &j.fit {
        Ok(f) => (Some(vector_error(&f.calibration, &window.distortion)), f.residual_rms),
        Err(_) => (None, f64::INFINITY),
    };
    let runaway = j.fit.as_ref().is_ok_and(|f| {
        f.warnings.iter().any(|w| matches!(w, magfit::fit::Warning::RefinementRejected { .. }))
    });
    Scored {
        actual,
        oracle: None,
        fuzzy: j.fuzzy_error,
        predicted: j.predicted_error.unwrap_or(f64::INFINITY),
        independent: j.prediction.map_or(f64::INFINITY, |p| p.independent),
        coverage: j.coverage,
        runaway,
        residual,
        indices: [j.indices.x_norm, j.indices.y_norm, j.indices.z_norm],
        accepted: j.verdict == Verdict::Accept,
    }
}

/// The best any judge can do on a window: `P(ε > max_error)` over `replicas` fresh
/// draws of the noise with the same directions, the same true distortion and the same
/// misfit and drift (a simulated window only: a real one has no clean readings). The
/// realised ε of one window is one such draw, so even this oracle misorders windows
/// whose error is as likely above the limit as below; its ROC AUC is the ceiling.
pub fn oracle(window: &Window, replicas: usize, max_error: f64, seed: u64) -> f64 {
    let mut rng = Random::new(seed);
    let sigma = window.noise * window.distortion.field;
    let over = (0..replicas)
        .filter(|_| {
            // Fresh noise and wander (correlated as the window's were) on the same clean readings.
            let samples = window.realism.noisy(&mut rng, &window.clean, &window.distortion, sigma);
            magfit::fit(&samples, &magfit::FitOptions::default())
                .map_or(true, |f| vector_error(&f.calibration, &window.distortion) > max_error)
        })
        .count();
    over as f64 / replicas as f64
}

/// Area under the ROC curve of `score` (higher = more likely bad) against `bad`, with
/// ties counted half (the Mann–Whitney statistic). `NaN` when a class is empty.
///
/// ```
/// use magfit_lab::evaluate::roc_auc;
/// assert_eq!(roc_auc(&[0.1, 0.9, 0.2, 0.8], &[false, true, false, true]), 1.0);
/// ```
pub fn roc_auc(score: &[f64], bad: &[bool]) -> f64 {
    let ranks = ranks(score);
    let n_bad = bad.iter().filter(|&&b| b).count() as f64;
    let n_good = bad.len() as f64 - n_bad;
    let rank_sum: f64 = ranks.iter().zip(bad).filter(|(_, &b)| b).map(|(r, _)| r).sum();
    (rank_sum - n_bad * (n_bad + 1.0) / 2.0) / (n_bad * n_good)
}

/// Spearman's rank correlation.
pub fn spearman(a: &[f64], b: &[f64]) -> f64 {
    let (ra, rb) = (ranks(a), ranks(b));
    let n = ra.len() as f64;
    let mean = (n + 1.0) / 2.0;
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in ra.iter().zip(&rb) {
        sab += (x - mean) * (y - mean);
        saa += (x - mean) * (x - mean);
        sbb += (y - mean) * (y - mean);
    }
    sab / libm::sqrt(saa * sbb)
}

/// 1-based ranks, ties given their average rank.
fn ranks(v: &[f64]) -> Vec<f64> {
    let mut order: Vec<usize> = (0..v.len()).collect();
    order.sort_by(|&a, &b| v[a].total_cmp(&v[b]));
    let mut r = alloc::vec![0.0; v.len()];
    let mut i = 0;
    while i < order.len() {
        let mut j = i;
        while j + 1 < order.len() && v[order[j + 1]] == v[order[i]] {
            j += 1;
        }
        let avg = (i + j) as f64 / 2.0 + 1.0;
        for &k in &order[i..=j] {
            r[k] = avg;
        }
        i = j + 1;
    }
    r
}

/// How one judge did.
#[derive(Debug, Clone, PartialEq)]
pub struct JudgeQuality {
    /// Its name.
    pub name: &'static str,
    /// ROC AUC.
    pub auc: f64,
    /// Spearman correlation of its prediction with the actual ε.
    pub spearman: f64,
}

/// An evaluation's outcome.
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluation {
    /// Windows simulated.
    pub windows: usize,
    /// Windows the fit refused (not scored).
    pub refused: usize,
    /// Scored windows labelled bad.
    pub bad: usize,
    /// Each judge's quality.
    pub judges: Vec<JudgeQuality>,
    /// How magfit's verdict did.
    pub verdict: VerdictRates,
}

/// How often the verdict was right, over the windows the fit did not refuse.
#[derive(Debug, Clone, PartialEq)]
pub struct VerdictRates {
    /// Share of bad windows rejected.
    pub bad_rejected: f64,
    /// Share of good windows accepted.
    pub good_accepted: f64,
    /// The mean of the two.
    pub balanced_accuracy: f64,
    /// Accepted windows whose ε exceeds twice the limit.
    pub accepted_over_twice: usize,
    /// The accepted windows of largest ε, worst first (at most five; indices into the
    /// scored windows).
    pub worst_accepted: Vec<usize>,
}

/// The verdict's rates over scored windows.
pub fn verdict_rates(scored: &[Scored], max_error: f64) -> VerdictRates {
    let fitted = || scored.iter().enumerate().filter_map(|(i, s)| s.actual.map(|a| (i, a, s.accepted)));
    let share = |bad: bool, accepted: bool| {
        let all = fitted().filter(|(_, a, _)| (*a > max_error) == bad).count();
        let hit = fitted().filter(|(_, a, acc)| (*a > max_error) == bad && *acc == accepted).count();
        if all == 0 {
            f64::NAN
        } else {
            hit as f64 / all as f64
        }
    };
    let (bad_rejected, good_accepted) = (share(true, false), share(false, true));
    let mut accepted: Vec<(usize, f64)> =
        fitted().filter(|(_, _, acc)| *acc).map(|(i, a, _)| (i, a)).collect();
    accepted.sort_by(|a, b| b.1.total_cmp(&a.1));
    VerdictRates {
        bad_rejected,
        good_accepted,
        balanced_accuracy: (bad_rejected + good_accepted) / 2.0,
        accepted_over_twice: accepted.iter().filter(|(_, a)| *a > 2.0 * max_error).count(),
        worst_accepted: accepted.iter().take(5).map(|(i, _)| *i).collect(),
    }
}

/// What a judge predicts of a window (higher: more likely bad).
type Prediction = fn(&Scored) -> f64;

/// Score the judges over scored windows.
///
/// ```
/// use magfit_lab::evaluate::{evaluate, score, simulated_windows};
/// use magfit::judge::JudgeOptions;
///
/// let scored: Vec<_> = simulated_windows(60, 3).iter().map(|w| score(w, &JudgeOptions::default())).collect();
/// let e = evaluate(&scored, 0.01);
/// assert_eq!(e.windows, 60);
/// assert!(e.judges.iter().any(|j| j.name == "information-based"));
/// ```
pub fn evaluate(scored: &[Scored], max_error: f64) -> Evaluation {
    let fitted: Vec<&Scored> = scored.iter().filter(|s| s.actual.is_some()).collect();
    let actual: Vec<f64> = fitted.iter().map(|s| s.actual.unwrap_or(f64::INFINITY)).collect();
    let bad: Vec<bool> = actual.iter().map(|&a| a > max_error).collect();
    let judges: [(&'static str, Prediction); 7] = [
        ("magfit verdict", |s| if s.runaway { f64::INFINITY } else { s.predicted }),
        ("information-based", |s| s.predicted),
        ("independent residuals", |s| s.independent),
        ("paper fuzzy", |s| s.fuzzy),
        ("coverage only", |s| 1.0 - s.coverage),
        ("residual only", |s| s.residual),
        ("oracle (ceiling)", |s| s.oracle.unwrap_or(f64::NAN)),
    ];
    Evaluation {
        windows: scored.len(),
        refused: scored.len() - fitted.len(),
        bad: bad.iter().filter(|&&b| b).count(),
        judges: judges
            .iter()
            .filter(|(name, _)| !name.starts_with("oracle") || fitted.iter().all(|s| s.oracle.is_some()))
            .map(|(name, f)| {
                let p: Vec<f64> = fitted.iter().map(|s| f(s)).collect();
                JudgeQuality { name, auc: roc_auc(&p, &bad), spearman: spearman(&p, &actual) }
            })
            .collect(),
        verdict: verdict_rates(scored, max_error),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn auc_and_spearman_by_hand() {
        // Bad windows score 3 and 4, good 1 and 2: perfect separation.
        assert_eq!(roc_auc(&[1.0, 3.0, 2.0, 4.0], &[false, true, false, true]), 1.0);
        // Bad 1 and 3 against good 2 and 2.5: two of the four pairs are ordered.
        assert_eq!(roc_auc(&[1.0, 2.5, 2.0, 3.0], &[true, false, false, true]), 0.5);
        assert_eq!(roc_auc(&[1.0, 1.0], &[true, false]), 0.5);
        assert!((spearman(&[1.0, 2.0, 3.0], &[10.0, 20.0, 30.0]) - 1.0).abs() < 1e-12);
        assert!((spearman(&[1.0, 2.0, 3.0], &[3.0, 2.0, 1.0]) + 1.0).abs() < 1e-12);
        assert_eq!(ranks(&[5.0, 1.0, 5.0]), alloc::vec![2.5, 1.0, 2.5]);
    }
}

/// The paper's fuzzy system tuned on scored windows.
#[derive(Debug, Clone, PartialEq)]
pub struct Tuned {
    /// Membership breakpoints `(lo, mid, hi)` of X, Y, Z normalised.
    pub breakpoints: [[f64; 3]; 3],
    /// log₁₀ ε of the outputs S, M, L.
    pub outputs: [f64; 3],
    /// RMS of log₁₀(fuzzy / actual) over the windows.
    pub rms_log_error: f64,
}

/// Tune the paper's membership breakpoints and output constants to predict log₁₀ ε.
///
/// For given breakpoints the TSK output is linear in the three output constants, so
/// those come from least squares; the breakpoints are chosen by coordinate descent over
/// the quantiles of each index (keeping `lo < mid < hi`).
pub fn tune(scored: &[Scored]) -> Tuned {
    use magfit::judge::rules::{system_with, OUTPUTS};
    let fitted: Vec<&Scored> = scored.iter().filter(|s| s.actual.is_some()).collect();
    let target: Vec<f64> =
        fitted.iter().map(|s| libm::log10(s.actual.unwrap_or(1.0).clamp(1e-4, 1.0))).collect();
    let inputs: Vec<[f64; 3]> = fitted.iter().map(|s| s.indices).collect();
    // Candidate breakpoints: 2.5 %, 5 %, … 97.5 % quantiles of each index.
    let quantiles: Vec<Vec<f64>> = (0..3)
        .map(|k| {
            let mut v: Vec<f64> = inputs.iter().map(|x| x[k]).collect();
            v.sort_by(f64::total_cmp);
            (1..40).map(|q| v[(q * (v.len() - 1)) / 40]).collect()
        })
        .collect();
    let evaluate = |bp: &[[f64; 3]; 3]| -> ([f64; 3], f64) {
        let system = system_with(bp);
        // Normal equations of Σ (Σ_l f_l o_l − t)², f_l = share of firing with output l.
        let mut ata = nalgebra::Matrix3::<f64>::zeros();
        let mut atb = nalgebra::Vector3::<f64>::zeros();
        let features: Vec<nalgebra::Vector3<f64>> = inputs
            .iter()
            .map(|x| {
                let w = system.firing(x);
                let total: f64 = w.iter().sum::<f64>().max(f64::MIN_POSITIVE);
                let mut f = nalgebra::Vector3::zeros();
                for (w, r) in w.iter().zip(&system.rules) {
                    f[r.consequent] += w / total;
                }
                f
            })
            .collect();
        for (f, t) in features.iter().zip(&target) {
            ata += f * f.transpose();
            atb += f * *t;
        }
        let o = ata.try_inverse().map_or(nalgebra::Vector3::from(OUTPUTS), |inv| inv * atb);
        let sse: f64 = features.iter().zip(&target).map(|(f, t)| (f.dot(&o) - t) * (f.dot(&o) - t)).sum();
        ([o[0], o[1], o[2]], libm::sqrt(sse / target.len() as f64))
    };
    let mut best = [[0.0; 3]; 3];
    for k in 0..3 {
        best[k] = [quantiles[k][9], quantiles[k][19], quantiles[k][29]];
    }
    let (mut outputs, mut score) = evaluate(&best);
    for _sweep in 0..3 {
        for k in 0..3 {
            for j in 0..3 {
                for &candidate in &quantiles[k] {
                    let mut trial = best;
                    trial[k][j] = candidate;
                    if !(trial[k][0] < trial[k][1] && trial[k][1] < trial[k][2]) {
                        continue;
                    }
                    let (o, s) = evaluate(&trial);
                    // Only a real gain moves a breakpoint: gains at rounding level would make
                    // the result hinge on the last bits of the indices.
                    if s < score - 1e-6 && o[0] < o[1] && o[1] < o[2] {
                        (best, outputs, score) = (trial, o, s);
                    }
                }
            }
        }
    }
    Tuned { breakpoints: best, outputs, rms_log_error: score }
}

#[cfg(test)]
mod quality {
    use super::*;

    /// The constants in `rules.rs` are exactly what `magfit tune-fuzzy --windows 3000
    /// --seed 1` prints: rerunning the tuning reproduces the code.
    #[test]
    fn the_fuzzy_constants_are_the_tuning_commands_output() {
        let options = JudgeOptions::default();
        let scored: Vec<Scored> = simulated_windows(3000, 1).iter().map(|w| score(w, &options)).collect();
        let t = tune(&scored);
        let round = |x: f64| libm::round(x * 1e4) / 1e4;
        assert_eq!(t.breakpoints.map(|b| b.map(round)), magfit::judge::rules::BREAKPOINTS);
        assert_eq!(t.outputs.map(round), magfit::judge::rules::OUTPUTS);
    }

    /// On windows the fuzzy system was not tuned on, the information-based judge ranks
    /// bad windows above good ones far better than the paper's indices or the residual.
    #[test]
    fn the_information_based_judge_separates_bad_windows_best() {
        let options = JudgeOptions::default();
        let scored: Vec<Scored> = simulated_windows(600, 7).iter().map(|w| score(w, &options)).collect();
        let e = evaluate(&scored, 0.01);
        assert!(e.bad > 50 && e.bad < 500, "{} bad", e.bad);
        let auc = |name: &str| e.judges.iter().find(|j| j.name == name).unwrap().auc;
        assert!(auc("information-based") > 0.97, "{:?}", e.judges);
        for other in ["paper fuzzy", "coverage only", "residual only"] {
            assert!(auc("information-based") > auc(other) + 0.03, "{:?}", e.judges);
        }
        assert!(auc("paper fuzzy") > auc("residual only"), "{:?}", e.judges);
    }
}

/// How well the information-based prediction is calibrated: for each coverage class and
/// band of predicted error, the number of windows and the median of actual / predicted.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationRow {
    /// Coverage class (`full`, `walk`, `stretch` (real), `cap`, `band`, `circles`, `plane`).
    pub class: String,
    /// The band of predicted error, `[lo, hi)`.
    pub predicted: (f64, f64),
    /// Windows in the cell.
    pub windows: usize,
    /// Median of actual ε / predicted ε.
    pub median_ratio: f64,
}

/// Bands of predicted ε for [`calibration_table`].
pub const PREDICTED_BANDS: [(f64, f64); 4] =
    [(0.0, 0.005), (0.005, 0.01), (0.01, 0.03), (0.03, f64::INFINITY)];

/// The calibration of the information-based prediction over scored windows.
pub fn calibration_table(windows: &[Window], scored: &[Scored]) -> Vec<CalibrationRow> {
    let mut rows = Vec::new();
    for class in ["full", "walk", "stretch", "cap", "band", "circles", "plane"] {
        for band in PREDICTED_BANDS {
            let mut ratios: Vec<f64> = windows
                .iter()
                .zip(scored)
                .filter(|(w, s)| {
                    w.coverage.split(':').next() == Some(class)
                        && s.predicted.is_finite()
                        && (band.0..band.1).contains(&s.predicted)
                })
                .filter_map(|(_, s)| s.actual.map(|a| a / s.predicted))
                .collect();
            if ratios.is_empty() {
                continue;
            }
            ratios.sort_by(f64::total_cmp);
            let median = ratios[ratios.len() / 2];
            rows.push(CalibrationRow {
                class: class.into(),
                predicted: band,
                windows: ratios.len(),
                median_ratio: median,
            });
        }
    }
    rows
}
