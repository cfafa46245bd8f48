//! Which samples an accelerometer can give the tilt of: those where the sensor is still or
//! nearly, so that the accelerometer reads gravity alone.
//!
//! A sample is still when `| |a| − g | ≤ tolerance · g`, with a gyroscope `|ω| ≤
//! max_rate`, and both hold for a stretch of at least [`STILL_SECONDS`]. `g` is the median
//! `|a|` unless given, so the accelerometer's unit (m/s², g, counts) does not matter.
//!
//! The stretch matters. `|a|` hardly moves when a hand accelerates the sensor sideways
//! (0.4 m/s² across gravity changes `|a|` by 0.008 m/s² and tilts "down" by 2.3°). On
//! BROAD's rotation trials, the samples within 1 % of g and under 1 rad/s one at a time
//! are 1.7–2.6° (median) from the optical tilt while moving, and they pull the alignment
//! 6–25° from the optical mounting; with the optical tilt at the same samples it comes
//! out within 1° of it. The defaults: 2 % of g (an accelerometer's own scale errors
//! change `|a|` from pose to pose), 0.3 rad/s, 0.25 s.

use alloc::vec::Vec;
use nalgebra::Vector3;

/// The limits of "still".
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StillOptions {
    /// Gravity's magnitude in the accelerometer's unit; `None`: the median `|a|`.
    pub gravity: Option<f64>,
    /// Largest departure of `|a|` from gravity, as a share of it.
    pub tolerance: f64,
    /// Largest angular rate, rad/s (only with a gyroscope).
    pub max_rate: f64,
    /// Fewest consecutive samples a still stretch has: a hand passing through rest for a
    /// sample is still being accelerated sideways, which `|a|` hardly shows.
    pub min_run: usize,
}

impl Default for StillOptions {
    fn default() -> Self {
        Self { gravity: None, tolerance: 0.02, max_rate: 0.3, min_run: RUN_WITHOUT_TIMES }
    }
}

/// A still stretch lasts at least this long, seconds.
pub const STILL_SECONDS: f64 = 0.25;

/// Without times, a still stretch is at least this many samples.
pub const RUN_WITHOUT_TIMES: usize = 5;

/// The samples [`STILL_SECONDS`] take at the median step of `times` (seconds).
pub fn min_run(times: &[f64]) -> usize {
    let mut steps: Vec<f64> = times.windows(2).map(|w| w[1] - w[0]).filter(|s| *s > 0.0).collect();
    if steps.is_empty() {
        return RUN_WITHOUT_TIMES;
    }
    let mid = steps.len() / 2;
    let step = *steps.select_nth_unstable_by(mid, f64::total_cmp).1;
    (libm::ceil(STILL_SECONDS / step) as usize).clamp(1, 10_000)
}

/// Gravity's magnitude as the readings show it: the median `|a|` of the finite readings
/// (`None` when there are none).
pub fn gravity(acc: &[Vector3<f64>]) -> Option<f64> {
    let mut norms: Vec<f64> = acc.iter().map(|a| a.norm()).filter(|n| n.is_finite() && *n > 0.0).collect();
    if norms.is_empty() {
        return None;
    }
    let mid = norms.len() / 2;
    Some(*norms.select_nth_unstable_by(mid, f64::total_cmp).1)
}

/// For each sample, whether the sensor was still enough for its accelerometer to give the
/// tilt. A non-finite reading is never still; `gyro`, when given, has one rate per sample.
pub fn still(acc: &[Vector3<f64>], gyro: Option<&[Vector3<f64>]>, options: &StillOptions) -> Vec<bool> {
    let Some(g) = options.gravity.or_else(|| gravity(acc)) else {
        return alloc::vec![false; acc.len()];
    };
    let mut out: Vec<bool> = acc
        .iter()
        .enumerate()
        .map(|(i, a)| {
            let calm = gyro.is_none_or(|w| w.get(i).is_some_and(|w| w.norm() <= options.max_rate));
            (a.norm() - g).abs() <= options.tolerance * g && calm
        })
        .collect();
    // Runs shorter than `min_run` are not still.
    let mut start = 0;
    while start < out.len() {
        let end = start + out[start..].iter().take_while(|&&s| s == out[start]).count();
        if out[start] && end - start < options.min_run {
            out[start..end].fill(false);
        }
        start = end;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_shaken_or_turning_sample_is_not_still() {
        let acc = [
            Vector3::new(0.0, 0.0, 9.81),
            Vector3::new(0.0, 6.93, 6.93),
            Vector3::new(0.0, 0.0, 10.1),
            Vector3::new(f64::NAN, 0.0, 9.8),
            Vector3::new(9.8, 0.0, 0.0),
        ];
        let rates =
            [Vector3::zeros(), Vector3::zeros(), Vector3::zeros(), Vector3::zeros(), Vector3::x() * 1.5];
        let one = StillOptions { min_run: 1, ..StillOptions::default() };
        assert_eq!(still(&acc, None, &one), [true, true, false, false, true]);
        assert_eq!(still(&acc, Some(&rates), &one), [true, true, false, false, false]);
        // The unit does not matter: the same readings in g.
        let in_g: Vec<Vector3<f64>> = acc.iter().map(|a| a / 9.81).collect();
        assert_eq!(still(&in_g, None, &one), [true, true, false, false, true]);
        // A stretch shorter than the run is not still.
        let two = StillOptions { min_run: 2, ..StillOptions::default() };
        assert_eq!(still(&acc, None, &two), [true, true, false, false, false]);
        assert_eq!(min_run(&[0.0, 0.01, 0.02, 0.03]), 25);
        assert_eq!(min_run(&[]), RUN_WITHOUT_TIMES);
    }
}
