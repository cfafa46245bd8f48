//! Vehicles that cannot tumble: a drive in level turns with small pitch and roll, a
//! compass mounted at an angle, and the truth to score a level-turn calibration against.
//!
//! Axes: the vehicle's (= the accelerometer's) are forward, right, down; the world's north,
//! east, down. The magnetometer reads `distortion.reading(mountᵀ · f)` for the field `f` in
//! the vehicle's axes; the accelerometer reads specific force, `−g · down`.

use crate::sim::{DistortionParts, Random};
use magfit::heading::{heading, wrap_deg};
use magfit::nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

/// Standard gravity, m/s².
pub const G: f64 = 9.80665;

/// A simulated drive.
#[derive(Debug, Clone)]
pub struct Drive {
    /// Samples.
    pub samples: usize,
    /// Full circles driven (a fraction leaves headings out); negative turns the other way.
    pub turns: f64,
    /// Amplitude of pitch and roll, degrees.
    pub tilt_deg: f64,
    /// Magnetometer noise, a share of the field per axis (1σ).
    pub noise: f64,
    /// Accelerometer noise, m/s² per axis (1σ): vibration and manoeuvres.
    pub acc_noise: f64,
    /// The site's inclination, degrees (positive down).
    pub inclination_deg: f64,
    /// The field's strength, input units.
    pub field: f64,
    /// The magnetometer's distortion.
    pub parts: DistortionParts,
    /// The magnetometer's axes against the vehicle's (magnetometer → vehicle).
    pub mount: Matrix3<f64>,
    /// The field the motors' current adds, input units per ampere (magnetometer axes);
    /// the current swings between 5 and 35 A.
    pub motor_field: Vector3<f64>,
    /// The site's declination, degrees east: the attitude's yaw and the GPS course are
    /// from true north.
    pub declination_deg: f64,
    /// The GPS course's noise, degrees (1σ).
    pub course_noise_deg: f64,
    /// Seed.
    pub seed: u64,
}

/// What a drive recorded, and its truth.
#[derive(Debug, Clone)]
pub struct Driven {
    /// Raw magnetometer readings.
    pub readings: Vec<Vector3<f64>>,
    /// Accelerometer readings, m/s² (specific force).
    pub acc: Vec<Vector3<f64>>,
    /// The true heading of the vehicle's forward axis, degrees from magnetic north.
    pub heading_deg: Vec<f64>,
    /// The vehicle's attitude, body (forward, right, down) to north-east-down (true north).
    pub attitude: Vec<UnitQuaternion<f64>>,
    /// The motors' current, amperes.
    pub current: Vec<f64>,
    /// The GPS course, degrees from true north, with its noise (a car's course is its
    /// heading: no sideslip).
    pub course_deg: Vec<f64>,
}

impl Drive {
    /// A level drive of `samples` over `turns` circles with `parts`' distortion; small
    /// noise, no tilt, the compass square on the vehicle.
    pub fn new(samples: usize, turns: f64, parts: DistortionParts, seed: u64) -> Self {
        Drive {
            samples,
            turns,
            tilt_deg: 0.0,
            noise: 0.005,
            acc_noise: 0.05,
            inclination_deg: 64.0,
            field: 50.0,
            parts,
            mount: Matrix3::identity(),
            motor_field: Vector3::zeros(),
            declination_deg: 0.0,
            course_noise_deg: 0.0,
            seed,
        }
    }

    /// The field in north, east, down axes, unit.
    pub fn world(&self) -> Vector3<f64> {
        let i = self.inclination_deg.to_radians();
        Vector3::new(libm::cos(i), 0.0, libm::sin(i))
    }

    /// Drives: the heading sweeps `turns` circles at an uneven rate from a random start,
    /// pitch and roll wander as slow sines of `tilt_deg`.
    pub fn run(&self) -> Driven {
        let mut rng = Random::new(self.seed);
        let distortion = self.parts.distortion(self.field);
        let start = rng.range(0.0, 360.0);
        let (wobble, phase) = (rng.range(0.0, 0.15), rng.range(0.0, core::f64::consts::TAU));
        let (fr, fp, pr, pp) = (
            rng.range(2.0, 9.0),
            rng.range(2.0, 9.0),
            rng.range(0.0, core::f64::consts::TAU),
            rng.range(0.0, core::f64::consts::TAU),
        );
        let world = self.world();
        let mut out = Driven {
            readings: Vec::new(),
            acc: Vec::new(),
            heading_deg: Vec::new(),
            attitude: Vec::new(),
            current: Vec::new(),
            course_deg: Vec::new(),
        };
        for k in 0..self.samples {
            let f = k as f64 / self.samples as f64;
            let tau = core::f64::consts::TAU;
            let progress = f + wobble * libm::sin(tau * f + phase) / tau;
            let yaw = start + 360.0 * self.turns * progress;
            let roll = self.tilt_deg * libm::sin(tau * fr * f + pr);
            let pitch = self.tilt_deg * libm::sin(tau * fp * f + pp);
            let to_world =
                Rotation3::from_euler_angles(roll.to_radians(), pitch.to_radians(), yaw.to_radians());
            let field_vehicle = to_world.inverse() * world;
            let noise = Vector3::new(rng.normal(), rng.normal(), rng.normal()) * (self.noise * self.field);
            // The throttle follows the manoeuvres: a slow swing and a faster one.
            let current = 20.0 + 10.0 * libm::sin(tau * 3.0 * f) + 5.0 * libm::sin(tau * 17.0 * f + 1.0);
            let motor = self.motor_field * current;
            out.readings.push(distortion.reading(&(self.mount.transpose() * field_vehicle)) + motor + noise);
            let down = to_world.inverse() * Vector3::z();
            out.acc.push(-down * G + Vector3::new(rng.normal(), rng.normal(), rng.normal()) * self.acc_noise);
            out.heading_deg.push(yaw.rem_euclid(360.0));
            let true_yaw = (yaw + self.declination_deg).to_radians();
            out.attitude.push(UnitQuaternion::from_euler_angles(
                roll.to_radians(),
                pitch.to_radians(),
                true_yaw,
            ));
            out.current.push(current);
            let course_noise =
                if self.course_noise_deg > 0.0 { rng.normal() * self.course_noise_deg } else { 0.0 };
            out.course_deg.push((yaw + self.declination_deg + course_noise).rem_euclid(360.0));
        }
        out
    }

    /// The heading error of `calibration`, degrees RMS over level attitudes every 5° of
    /// heading, after removing its mean (the compass's yaw on the vehicle, which a level
    /// turn cannot see): noise-free readings of the true distortion, calibrated and tilt
    /// compensated with the vehicle's down after turning by `alignment` (magnetometer →
    /// vehicle).
    pub fn level_heading_error(&self, calibration: &magfit::Calibration, alignment: &Matrix3<f64>) -> f64 {
        let distortion = self.parts.distortion(self.field);
        let world = self.world();
        let errors: Vec<f64> = (0..72)
            .filter_map(|k| {
                let yaw = (k * 5) as f64;
                let to_vehicle = Rotation3::from_axis_angle(&Vector3::z_axis(), -yaw.to_radians());
                let raw = distortion.reading(&(self.mount.transpose() * (to_vehicle * world)));
                let h = heading(&Vector3::z(), &(alignment * calibration.apply(&raw)), &Vector3::x())?;
                Some(wrap_deg(h - yaw))
            })
            .collect();
        // The mean on the circle (the compass's yaw may be anything, 180° among them).
        let (sin, cos) = errors
            .iter()
            .fold((0.0, 0.0), |(s, c), e| (s + libm::sin(e.to_radians()), c + libm::cos(e.to_radians())));
        let mean = libm::atan2(sin, cos).to_degrees();
        libm::sqrt(errors.iter().map(|e| wrap_deg(e - mean).powi(2)).sum::<f64>() / errors.len() as f64)
    }
}
