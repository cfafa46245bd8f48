//! MotionCal, the calibration tool of PJRC's and Adafruit's boards: its rule for "good
//! enough", written from its published definitions (PJRC's MotionCal: `quality.c`,
//! `rawdata.c`, `magcal.c`, `gui.cpp`), so that magfit's stopping can be measured side by
//! side with the tool people use today. (Its calibration packet is the core's:
//! `magfit_io::motioncal::packet`.)
//!
//! MotionCal keeps a buffer of [`BUFFER`] raw samples; when it is full a new sample takes
//! the place of one of the closest pair (or, every `10 × gaps` samples while the gap error
//! is below 25, of the sample whose calibrated magnitude is furthest from the field). Every
//! 20 samples it fits: offset only below 40–99 samples, offset and per-axis gains below 150,
//! the full ellipsoid from 150 (Freescale's 4-, 7- and 10-element solvers, whose fit errors
//! are floored at 12 % and 7.5 % for the two smaller ones), and keeps a new fit only when
//! its fit error is at most the previous one's, aged by 2 % per fit, or when a bigger solver
//! gives at most 4 %. The buffer, calibrated by the kept fit, is then rated four ways
//! ([`Quality`]) and the calibration is "good" when all four are under MotionCal's
//! thresholds: gaps < 15, variance < 4.5 %, wobble < 4 %, fit error < 5 %.
//!
//! What differs: the fits are magfit's closed forms of the same models
//! ([`magfit::Model::Sphere`], [`magfit::Model::Axis`], [`magfit::Model::Ellipsoid`]) rather than
//! Freescale's eigen-solvers (both minimise the algebraic residual), the fit error is that
//! residual's definition applied to the fit (`100 · RMS((|c|² − B²) / 2B²)`), the field range
//! check (22–67 µT) is left out because the input's units are not known, and the random
//! choice within the closest pair is the later sample.

use alloc::vec::Vec;
use libm::sqrt;
use magfit::fit::{fit, FitOptions, Model};
use magfit::Calibration;
use nalgebra::Vector3;

/// Samples MotionCal keeps (`MAGBUFFSIZE`).
pub const BUFFER: usize = 650;
/// It fits after every this many samples.
const FIT_EVERY: usize = 20;

/// MotionCal's four numbers for a calibrated buffer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quality {
    /// Surface gap error: of its 100 equal-area regions, 1 for each empty one, 0.2 for one
    /// sample, 0.01 for two.
    pub gaps: f64,
    /// Magnitude variance: standard deviation of |calibrated| over its mean, %.
    pub variance: f64,
    /// Wobble: the mean offset of the regions' centroids from their ideal places on a
    /// sphere of the mean magnitude, over that magnitude, %.
    pub wobble: f64,
    /// Fit error of the kept fit, %.
    pub fit_error: f64,
}

impl Quality {
    /// MotionCal's test for a good calibration (`gui.cpp`).
    pub fn accepts(&self) -> bool {
        self.gaps < 15.0 && self.variance < 4.5 && self.wobble < 4.0 && self.fit_error < 5.0
    }

    /// The three numbers that rate the spread and shape of `calibrated`, with `fit_error`.
    pub fn of(calibrated: &[Vector3<f64>], fit_error: f64) -> Quality {
        let mut count = [0usize; 100];
        let mut sum = [Vector3::zeros(); 100];
        let mut magnitudes = Vec::with_capacity(calibrated.len());
        for c in calibrated {
            let r = region(c);
            count[r] += 1;
            sum[r] += c;
            magnitudes.push(c.norm());
        }
        let gaps = count
            .iter()
            .map(|&n| match n {
                0 => 1.0,
                1 => 0.2,
                2 => 0.01,
                _ => 0.0,
            })
            .sum();
        let n = magnitudes.len().max(1) as f64;
        let mean = magnitudes.iter().sum::<f64>() / n;
        let sd = sqrt(magnitudes.iter().map(|m| (m - mean) * (m - mean)).sum::<f64>() / n);
        let variance = if mean > 0.0 { sd / mean * 100.0 } else { 100.0 };
        let (mut off, mut filled) = (Vector3::zeros(), 0usize);
        for r in 0..100 {
            if count[r] > 0 {
                off += sum[r] / count[r] as f64 - ideal(r) * mean;
                filled += 1;
            }
        }
        let wobble =
            if filled == 0 || mean <= 0.0 { 100.0 } else { (off / filled as f64).norm() / mean * 100.0 };
        Quality { gaps, variance, wobble, fit_error }
    }
}

/// Its region of a direction: a polar cap of 1, temperate zones of 15 and tropics of 34
/// regions on each side, cut at latitudes ±42.84° and ±78.52°; longitude from −x.
fn region(p: &Vector3<f64>) -> usize {
    let longitude = libm::atan2(p.y, p.x) + core::f64::consts::PI;
    let latitude = core::f64::consts::FRAC_PI_2 - libm::atan2(libm::hypot(p.x, p.y), p.z);
    let slice = |k: f64| ((longitude * k / core::f64::consts::TAU) as usize).min(k as usize - 1);
    if latitude > 1.37046 {
        0
    } else if latitude < -1.37046 {
        99
    } else if latitude.abs() > 0.74776 {
        slice(15.0) + if latitude > 0.0 { 1 } else { 84 }
    } else {
        slice(34.0) + if latitude >= 0.0 { 16 } else { 50 }
    }
}

/// Its ideal centre of each region, as it defines them (the southern temperate zone's
/// longitudes included as published: they start one slot on).
fn ideal(r: usize) -> Vector3<f64> {
    let at = |longitude: f64, latitude: f64| {
        Vector3::new(
            -libm::cos(longitude) * libm::cos(latitude),
            -libm::sin(longitude) * libm::cos(latitude),
            libm::sin(latitude),
        )
    };
    let step = |k: f64, i: usize| (i as f64 + 0.5) * core::f64::consts::TAU / k;
    match r {
        0 => Vector3::z(),
        1..=15 => at(step(15.0, r - 1), 1.05911),
        16..=49 => at(step(34.0, r - 16), 0.37388),
        50..=83 => at(step(34.0, r - 50), -0.37388),
        84..=98 => at(step(15.0, r - 1), -1.05911),
        _ => -Vector3::z(),
    }
}

/// MotionCal's buffer, fits and rating, fed one raw sample at a time.
#[derive(Debug, Clone)]
pub struct MotionCal {
    buffer: Vec<Vector3<f64>>,
    /// Per buffered sample, the squared distance to its nearest other one, and which.
    nearest: Vec<(f64, usize)>,
    pushed: usize,
    runcount: usize,
    /// The kept fit: calibration, its fit error, the solver size (4, 7, 10).
    kept: Option<(Calibration, f64, usize)>,
    age: f64,
    quality: Option<Quality>,
}

impl Default for MotionCal {
    fn default() -> Self {
        MotionCal {
            buffer: Vec::with_capacity(BUFFER),
            nearest: Vec::with_capacity(BUFFER),
            pushed: 0,
            runcount: 0,
            kept: None,
            age: 100.0,
            quality: None,
        }
    }
}

impl MotionCal {
    /// Take one raw sample; after each of its fits, the rating of the buffer.
    pub fn push(&mut self, h: Vector3<f64>) -> Option<Quality> {
        self.pushed += 1;
        if self.buffer.len() < BUFFER {
            self.buffer.push(h);
            self.nearest.push((f64::INFINITY, 0));
            self.place(self.buffer.len() - 1);
        } else {
            let slot = self.discard();
            self.buffer[slot] = h;
            self.place(slot);
        }
        if self.pushed % FIT_EVERY != 0 || self.buffer.len() < 40 {
            return None;
        }
        self.fit();
        let (cal, fit_error, _) = self.kept?;
        let calibrated: Vec<_> = self.buffer.iter().map(|h| cal.apply(h)).collect();
        self.quality = Some(Quality::of(&calibrated, fit_error));
        self.quality
    }

    /// The latest rating.
    pub fn quality(&self) -> Option<Quality> {
        self.quality
    }

    /// The kept calibration.
    pub fn calibration(&self) -> Option<Calibration> {
        self.kept.map(|k| k.0)
    }

    fn fit(&mut self) {
        let n = self.buffer.len();
        let (model, floor, solver) = match n {
            0..=99 => (Model::Sphere, 12.0, 4),
            100..=149 => (Model::Axis, 7.5, 7),
            _ => (Model::Ellipsoid, 0.0, 10),
        };
        if self.kept.is_some() {
            self.age *= 1.02;
        }
        let Ok(f) =
            fit(&self.buffer, &FitOptions { model, refine: false, field: None, noise_correction: false })
        else {
            return;
        };
        let cal = f.calibration;
        let b2 = cal.field * cal.field;
        let squares = self.buffer.iter().map(|h| {
            let r = (cal.apply(h).norm_squared() - b2) / (2.0 * b2);
            r * r
        });
        let rms = sqrt(squares.sum::<f64>() / n as f64);
        let error = (100.0 * rms).max(floor);
        let better = match self.kept {
            None => true,
            Some((_, _, kept_solver)) => error <= self.age || (solver > kept_solver && error <= 4.0),
        };
        if better {
            self.kept = Some((cal, error, solver));
            self.age = error.max(2.0);
        }
    }

    /// Which buffered sample gives way to a new one.
    fn discard(&mut self) -> usize {
        if let (Some(q), Some((cal, _, _))) = (self.quality, self.kept) {
            if q.gaps < 25.0 {
                self.runcount += 1;
                if self.runcount as f64 > q.gaps.max(1.0) * 10.0 {
                    self.runcount = 0;
                    let off = |h: &Vector3<f64>| (cal.apply(h).norm() - cal.field).abs();
                    return (0..self.buffer.len())
                        .max_by(|&a, &b| off(&self.buffer[a]).total_cmp(&off(&self.buffer[b])))
                        .unwrap_or(0);
                }
            } else {
                self.runcount = 0;
            }
        }
        // The closest pair: the later of its two.
        let (i, &(_, j)) = self
            .nearest
            .iter()
            .enumerate()
            .min_by(|a, b| a.1 .0.total_cmp(&b.1 .0))
            .expect("the buffer is full");
        i.max(j)
    }

    /// Keep the nearest-neighbour table right after `slot` got a new sample.
    fn place(&mut self, slot: usize) {
        let p = self.buffer[slot];
        let mut stale = Vec::new();
        let mut best = (f64::INFINITY, slot);
        for i in 0..self.buffer.len() {
            if i == slot {
                continue;
            }
            let d = (self.buffer[i] - p).norm_squared();
            if d < best.0 {
                best = (d, i);
            }
            if self.nearest[i].1 == slot && self.nearest[i].0.is_finite() {
                stale.push(i);
            } else if d < self.nearest[i].0 {
                self.nearest[i] = (d, slot);
            }
        }
        self.nearest[slot] = best;
        for i in stale {
            self.nearest[i] = self.nearest_of(i);
        }
    }

    fn nearest_of(&self, i: usize) -> (f64, usize) {
        let p = self.buffer[i];
        (0..self.buffer.len())
            .filter(|&j| j != i)
            .map(|j| ((self.buffer[j] - p).norm_squared(), j))
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .unwrap_or((f64::INFINITY, i))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn its_regions_are_a_hundred_and_their_ideal_centres_fall_in_them() {
        // The northern temperate and both tropical zones: each ideal centre lies in its
        // own region (the southern temperate zone's published centres are one slot on).
        for r in (0..84).chain(99..100) {
            assert_eq!(region(&ideal(r)), r, "region {r}");
        }
        for r in 84..99 {
            let got = region(&ideal(r));
            assert!((84..99).contains(&got), "region {r} → {got}");
        }
    }

    #[test]
    fn a_sphere_turned_everywhere_rates_well_and_a_cap_does_not() {
        let all: Vec<_> = magfit::sphere_grid(600).iter().map(|u| u * 50.0).collect();
        let q = Quality::of(&all, 0.5);
        assert!(q.accepts(), "{q:?}");
        assert!(q.gaps < 1.0 && q.variance < 1e-9 && q.wobble < 2.0, "{q:?}");
        let cap: Vec<_> = all.iter().copied().filter(|u| u.z > 25.0).collect();
        let q = Quality::of(&cap, 0.5);
        assert!(!q.accepts() && q.gaps > 50.0, "{q:?}");
    }

    #[test]
    fn the_buffer_stays_at_its_size_and_keeps_the_nearest_table_right() {
        let mut m = MotionCal::default();
        let grid = magfit::sphere_grid(900);
        for (k, u) in grid.iter().chain(grid.iter()).enumerate() {
            m.push(u * 40.0 + Vector3::new(5.0, -3.0, 1.0) + Vector3::repeat((k % 7) as f64 * 0.01));
        }
        assert_eq!(m.buffer.len(), BUFFER);
        for i in 0..BUFFER {
            assert_eq!(m.nearest[i].0, m.nearest_of(i).0, "sample {i}");
        }
        let q = m.quality().unwrap();
        assert!(q.accepts(), "{q:?}");
        assert!((m.calibration().unwrap().offset - Vector3::new(5.0, -3.0, 1.0)).norm() < 0.1);
    }
}
