//! Heading against an independent truth: recordings with a reference orientation (BROAD's
//! optical motion capture) and an accelerometer.
//!
//! Per recording, at the samples where the accelerometer gives the tilt
//! (`magfit::heading::still`), magfit's tilt-compensated heading of the sensor's +x axis
//! is compared with the reference's, after removing one constant offset (the reference's
//! north was set on the magnetometer, within a few degrees of magnetic north). Each step
//! is scored on its own: the raw readings, the blind calibration, the blind calibration
//! turned by the alignment found from the still samples, and the orientation-aided
//! calibration with its mounting (the truth's own heading, whose error is the floor: the
//! noise, the accelerometer's tilt error and the field's variation over the room). The
//! alignment found is set against the truth's mounting.

use magfit::fit::oriented::{fit_recording, OrientedOptions, Recording};
use magfit::heading::{align, heading, still, wrap_deg};
use magfit::nalgebra::{Matrix3, UnitQuaternion, Vector3};
use magfit::Options;
use serde::Serialize;

/// A recording's columns, one value per row.
pub struct HeadingColumns<'a> {
    /// Seconds.
    pub times: &'a [f64],
    /// Raw magnetometer readings.
    pub readings: &'a [Vector3<f64>],
    /// Reference orientation, sensor → world (east, north, up).
    pub rotations: &'a [Option<UnitQuaternion<f64>>],
    /// Metres, when known (the truth then fits the field's gradient).
    pub positions: Option<&'a [Option<Vector3<f64>>]>,
    /// The movement phase (the truth is fitted on it).
    pub movement: &'a [bool],
    /// Accelerometer readings (specific force).
    pub acc: &'a [Option<Vector3<f64>>],
    /// Angular rate, rad/s, when known.
    pub gyro: Option<&'a [Vector3<f64>]>,
}

/// One recording's headings against the reference.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HeadingTrial {
    /// Its name.
    pub name: String,
    /// Still samples with a reference orientation (the samples scored).
    pub still: usize,
    /// RMS heading error, degrees, after one constant offset: raw readings.
    pub raw_deg: f64,
    /// … the blind calibration, the magnetometer's axes taken as the accelerometer's.
    pub calibrated_deg: f64,
    /// … the blind calibration and the alignment found (`None`: not determined).
    pub aligned_deg: Option<f64>,
    /// … the orientation-aided calibration and its mounting: the floor.
    pub truth_deg: f64,
    /// … the same with the reference's tilt instead of the accelerometer's: what the
    /// accelerometer adds to the floor.
    pub truth_reference_tilt_deg: f64,
    /// The blind calibration's own part: its heading against the truth calibration's at
    /// the same samples and tilt (no noise, no reference), degrees RMS after one offset.
    pub calibration_part_deg: f64,
    /// The same for the raw readings.
    pub raw_part_deg: f64,
    /// One sample's heading noise: the truth's residual per axis over the horizontal field.
    pub noise_deg: f64,
    /// What magfit predicted of the calibration (and the alignment, when determined) at
    /// the truth's dip, degrees.
    pub predicted_deg: Option<f64>,
    /// The blind calibration's full-sphere error against the truth, a share.
    pub vector_error: Option<f64>,
    /// The alignment found: its angle and its 95 % radius, degrees.
    pub alignment_deg: Option<(f64, f64)>,
    /// The truth's mounting, degrees.
    pub mounting_deg: f64,
    /// The angle between the alignment found and the truth's mounting, degrees.
    pub alignment_error_deg: Option<f64>,
    /// The dip measured and the truth's (its world field), degrees.
    pub dip_deg: (Option<f64>, f64),
}

/// RMS of the wrapped differences after their circular mean, degrees.
fn rms_after_offset(diffs: &[f64]) -> f64 {
    if diffs.is_empty() {
        return f64::NAN;
    }
    let (s, c) = diffs
        .iter()
        .fold((0.0, 0.0), |(s, c), d| (s + libm::sin(d.to_radians()), c + libm::cos(d.to_radians())));
    let mean = libm::atan2(s, c).to_degrees();
    libm::sqrt(diffs.iter().map(|d| wrap_deg(d - mean).powi(2)).sum::<f64>() / diffs.len() as f64)
}

fn angle_deg(m: &Matrix3<f64>) -> f64 {
    libm::acos(((m.trace() - 1.0) / 2.0).clamp(-1.0, 1.0)).to_degrees()
}

/// Score one recording.
pub fn score_heading(
    name: &str,
    c: &HeadingColumns<'_>,
    options: &Options,
) -> Result<HeadingTrial, magfit::Error> {
    let moving = |i: usize| c.movement.get(i).copied().unwrap_or(false);
    let recording = Recording {
        times: c.times,
        readings: c.readings,
        rotations: c.rotations,
        positions: c.positions,
        keep: &moving,
    };
    let oriented = OrientedOptions { gradient: c.positions.is_some(), ..OrientedOptions::default() };
    let truth = fit_recording(&recording, None, &oriented)?;
    let mounting = truth.fit.alignment.to_rotation_matrix().into_inner();
    let world = truth.fit.field_world;
    let true_dip = libm::asin(-world.z / world.norm()).to_degrees();
    let blind = magfit::pipeline::calibrate_timed(c.readings.to_vec(), c.times, options);
    let calibration = blind.calibration().copied().ok_or(magfit::Error::NotEllipsoid)?;
    let distortion = magfit::Distortion::undone_by(&truth.fit.calibration);
    // The tilt: where the accelerometer reads gravity alone.
    let acc: Vec<Vector3<f64>> = c.acc.iter().map(|a| a.unwrap_or(Vector3::repeat(f64::NAN))).collect();
    let options_still = still::StillOptions { min_run: still::min_run(c.times), ..Default::default() };
    let calm = still::still(&acc, c.gyro, &options_still);
    let (rows, down, calibrated) = magfit::heading::still_pairs(c.readings, &acc, &calm, &calibration, false);
    let alignment = align::align(&down, &calibrated, Some(true_dip)).ok();
    let covariance = alignment.as_ref().map(|a| a.covariance_matrix());
    let predicted = blind
        .judgement
        .predicted_error
        .map(|e| magfit::heading::predicted_error_deg(e, true_dip, covariance.as_ref()));
    // The reference at the magnetometer's time: it lags the reference by `lag`.
    let step = (c.times[c.times.len() - 1] - c.times[0]) / (c.times.len() - 1).max(1) as f64;
    let shift = (truth.lag / step).round() as isize;
    let x = Vector3::x();
    let mut diffs: [Vec<f64>; 5] = Default::default();
    let mut parts: [Vec<f64>; 2] = Default::default();
    for (k, &i) in rows.iter().enumerate() {
        let Some(q) = usize::try_from(i as isize - shift).ok().and_then(|j| *c.rotations.get(j)?) else {
            continue;
        };
        let axis = q * x;
        let reference = wrap_deg(libm::atan2(axis.x, axis.y).to_degrees());
        let d = down[k];
        let reference_down = q.inverse() * -Vector3::z();
        let m = calibrated[k];
        let t = mounting * truth.fit.calibration.apply(&c.readings[i]);
        let candidates = [
            heading(&d, &c.readings[i], &x),
            heading(&d, &m, &x),
            alignment.as_ref().and_then(|a| heading(&d, &(a.rotation() * m), &x)),
            heading(&d, &t, &x),
            heading(&reference_down, &t, &x),
        ];
        for (list, h) in diffs.iter_mut().zip(candidates) {
            if let Some(h) = h {
                list.push(wrap_deg(h - reference));
            }
        }
        if let (Some(raw), Some(blind), Some(truth)) = (candidates[0], candidates[1], candidates[3]) {
            parts[0].push(wrap_deg(raw - truth));
            parts[1].push(wrap_deg(blind - truth));
        }
    }
    let horizontal = libm::hypot(world.x, world.y);
    Ok(HeadingTrial {
        name: name.to_string(),
        still: diffs[1].len(),
        raw_deg: rms_after_offset(&diffs[0]),
        calibrated_deg: rms_after_offset(&diffs[1]),
        aligned_deg: alignment.as_ref().map(|_| rms_after_offset(&diffs[2])),
        truth_deg: rms_after_offset(&diffs[3]),
        truth_reference_tilt_deg: rms_after_offset(&diffs[4]),
        raw_part_deg: rms_after_offset(&parts[0]),
        calibration_part_deg: rms_after_offset(&parts[1]),
        noise_deg: (truth.fit.residual_rms / libm::sqrt(3.0) / horizontal).to_degrees(),
        predicted_deg: predicted,
        vector_error: Some(magfit::vector_error(&calibration, &distortion)),
        alignment_deg: alignment.as_ref().map(|a| (a.angle_deg, a.uncertainty_deg)),
        mounting_deg: angle_deg(&mounting),
        alignment_error_deg: alignment.as_ref().map(|a| angle_deg(&(a.rotation() * mounting.transpose()))),
        dip_deg: (alignment.as_ref().map(|a| a.dip_deg), true_dip),
    })
}

/// A simulated IMU: a magnetometer under a distortion, turned by `misalignment` against
/// an accelerometer, both read at rest at the attitudes a coverage pattern visits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Imu {
    /// The magnetometer (field, inclination, distortion, noise, samples, coverage, seed).
    pub magnetometer: crate::sim::Simulation,
    /// `R`, the magnetometer's axes into the accelerometer's (orthogonal).
    pub misalignment: Matrix3<f64>,
    /// Gravity, in the accelerometer's unit.
    pub gravity: f64,
    /// The accelerometer's noise σ per axis, same unit.
    pub acc_noise: f64,
}

/// What an [`Imu`] read, and the truth.
#[derive(Debug, Clone, PartialEq)]
pub struct ImuSimulated {
    /// Raw magnetometer readings.
    pub magnetometer: crate::sim::Simulated,
    /// Accelerometer readings: specific force, `g·up` in its axes plus noise.
    pub acc: Vec<Vector3<f64>>,
    /// The magnetic heading of the accelerometer's +x at each sample, degrees 0–360.
    pub heading_deg: Vec<f64>,
}

/// The world of the simulator (`sim::earth_field`): x east, y magnetic north, z up.
fn world_field(inclination_deg: f64) -> Vector3<f64> {
    let i = inclination_deg.to_radians();
    Vector3::new(0.0, libm::cos(i), -libm::sin(i))
}

/// An attitude, world → accelerometer, that puts the world's field along `field` (unit,
/// accelerometer axes), turned about it by `twist` radians.
fn attitude(field: &Vector3<f64>, world: &Vector3<f64>, twist: f64) -> Matrix3<f64> {
    let onto = magfit::nalgebra::Rotation3::rotation_between(world, field).unwrap_or_else(|| {
        magfit::nalgebra::Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
    });
    let about =
        magfit::nalgebra::Rotation3::from_axis_angle(&magfit::nalgebra::Unit::new_normalize(*field), twist);
    (about * onto).into_inner()
}

impl Imu {
    /// Run it: the magnetometer's field directions from its coverage, each visited at an
    /// attitude turned at random about the field.
    pub fn run(&self) -> ImuSimulated {
        let sim = &self.magnetometer;
        let mut rng = crate::sim::Random::new(sim.seed);
        let directions = crate::sim::directions(&mut rng, sim.coverage, sim.samples, sim.inclination_deg);
        let world = world_field(sim.inclination_deg);
        let mut acc = Vec::with_capacity(directions.len());
        let mut heading_deg = Vec::with_capacity(directions.len());
        for u in &directions {
            let c = attitude(&(self.misalignment * u), &world, rng.range(0.0, 2.0 * std::f64::consts::PI));
            let noise = Vector3::new(rng.normal(), rng.normal(), rng.normal()) * self.acc_noise;
            acc.push(c * Vector3::z() * self.gravity + noise);
            // The accelerometer's +x in the world: east and north parts.
            let x = c.transpose() * Vector3::x();
            let h = libm::atan2(x.x, x.y).to_degrees();
            heading_deg.push(if h < 0.0 { h + 360.0 } else { h });
        }
        let magnetometer = sim.observe(&mut rng, directions);
        ImuSimulated { magnetometer, acc, heading_deg }
    }
}

/// The heading error of a calibration and an alignment against the truth of `imu`, degrees
/// RMS over level attitudes (the accelerometer's z up) at every 5° of heading: noise-free
/// readings of the true distortion, calibrated, turned by `alignment`, tilt-compensated.
pub fn level_heading_error(
    imu: &Imu,
    truth: &magfit::Distortion,
    calibration: &magfit::Calibration,
    alignment: &Matrix3<f64>,
) -> f64 {
    let world = world_field(imu.magnetometer.inclination_deg);
    let mut sum = 0.0;
    let mut n = 0.0;
    for k in 0..72 {
        let yaw = (k * 5) as f64;
        // Level, +x at `yaw` clockwise from north: world → accelerometer.
        let c = magfit::nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), (yaw - 90.0).to_radians())
            .into_inner();
        // c maps world east-north-up so that +x points at `yaw`.
        let field_acc = c * world;
        let raw = truth.reading(&(imu.misalignment.transpose() * field_acc));
        let m = alignment * calibration.apply(&raw);
        if let Some(h) = heading(&-Vector3::z(), &m, &Vector3::x()) {
            sum += wrap_deg(h - yaw).powi(2);
            n += 1.0;
        }
    }
    libm::sqrt(sum / n)
}

/// [`level_heading_error`] over tilted attitudes as well: roll and pitch of 0 and
/// ±`magfit::heading::TILT_DEG` at every 15° of heading, the grid
/// `magfit::heading::predicted_error_tilted_deg` predicts over.
pub fn tilted_heading_error(
    imu: &Imu,
    truth: &magfit::Distortion,
    calibration: &magfit::Calibration,
    alignment: &Matrix3<f64>,
) -> f64 {
    let enu = world_field(imu.magnetometer.inclination_deg);
    // North, east, down.
    let ned = Vector3::new(enu.y, enu.x, -enu.z);
    // The accelerometer's axes here are forward, left, up: forward, right, down flipped.
    let flip = Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, -1.0));
    let t = magfit::heading::TILT_DEG;
    let mut sum = 0.0;
    let mut n = 0.0;
    for k in 0..24 {
        for roll in [-t, 0.0, t] {
            for pitch in [-t, 0.0, t] {
                let yaw = (k * 15) as f64;
                let to_world = magfit::nalgebra::Rotation3::from_euler_angles(
                    roll.to_radians(),
                    pitch.to_radians(),
                    yaw.to_radians(),
                );
                let to_acc = flip * to_world.inverse().into_inner();
                let raw = truth.reading(&(imu.misalignment.transpose() * (to_acc * ned)));
                let m = alignment * calibration.apply(&raw);
                if let Some(h) = heading(&(to_acc * Vector3::z()), &m, &Vector3::x()) {
                    sum += wrap_deg(h - yaw).powi(2);
                    n += 1.0;
                }
            }
        }
    }
    libm::sqrt(sum / n)
}

/// Area under the ROC curve of a score separating the bad (`true`) from the good: the
/// share of (bad, good) pairs it ranks bad above good, ties counted half.
pub fn auc(scored: &[(f64, bool)]) -> f64 {
    let bad: Vec<f64> = scored.iter().filter(|s| s.1).map(|s| s.0).collect();
    let good: Vec<f64> = scored.iter().filter(|s| !s.1).map(|s| s.0).collect();
    let mut wins = 0.0;
    for b in &bad {
        for g in &good {
            wins += if b > g {
                1.0
            } else if b == g {
                0.5
            } else {
                0.0
            };
        }
    }
    wins / (bad.len() * good.len()) as f64
}
