//! `magfit simulate`: the flags checked and turned into a [`Simulation`] (or a vehicle's
//! [`Drive`](crate::vehicle::Drive), or an IMU's [`Imu`](crate::heading::Imu)), the faults
//! applied, and what the command writes: the table of readings, the `--truth` document and
//! the lines a board would print (`--stream`).

use crate::sim::{
    non_orthogonality, random_distortion, Coverage, DistortionParts, Faults, Glitch, Random, Realism,
    Simulation,
};
use magfit::nalgebra::{Matrix3, UnitQuaternion, Vector3};
use magfit::{Calibration, Distortion};
use magfit_io::Error;
use serde::Serialize;
use std::io::Write;

/// What to simulate: the flags of `magfit simulate`, under the same names.
#[derive(Debug, Clone, PartialEq)]
pub struct SimulateOptions {
    /// Field strength (µT, or any unit).
    pub field: f64,
    /// Inclination of the field, degrees.
    pub inclination: f64,
    /// Hard-iron offset, replacing the drawn one.
    pub offset: Option<[f64; 3]>,
    /// Soft iron as XX, YY, ZZ, XY, XZ, YZ (symmetric positive definite).
    pub soft_iron: Option<[f64; 6]>,
    /// Non-orthogonality angles, degrees.
    pub non_orthogonality: Option<[f64; 3]>,
    /// Draw a random distortion (from a stream of its own: it does not change with N).
    pub random_distortion: bool,
    /// Noise, RMS in the field's units.
    pub noise: f64,
    /// Number of samples.
    pub samples: usize,
    /// Random seed.
    pub seed: u64,
    /// Coverage pattern, as `--coverage` names it (`full`, `walk`, `cap:DEG` …).
    pub coverage: String,
    /// Share of outliers.
    pub outliers: f64,
    /// A glitch kind, with `glitch_share`.
    pub glitch: Option<Glitch>,
    /// Share of the samples the glitch hits.
    pub glitch_share: f64,
    /// A disturbance, `START:LEN:SIZE`.
    pub disturbance: Option<String>,
    /// Saturation level.
    pub saturate: Option<f64>,
    /// Offset drift over the recording, multiple of the field along x.
    pub drift: f64,
    /// AR(1) correlation of the noise.
    pub correlation: f64,
    /// Slow wander of the field strength, RMS fraction.
    pub wander: f64,
    /// The wander's correlation time, samples.
    pub wander_time: f64,
    /// Non-ellipsoidal distortion, fraction of the field.
    pub misfit: f64,
    /// Quantisation step (0: none).
    pub quantum: f64,
    /// Write the accelerometer and the true heading too.
    pub accelerometer: bool,
    /// The magnetometer's mounting, roll, pitch, yaw in degrees, after `axes`.
    pub misalignment: Option<[f64; 3]>,
    /// The magnetometer's axes in the accelerometer's, like `+y,+x,-z`.
    pub axes: Option<String>,
    /// The accelerometer's noise, m/s² RMS.
    pub acc_noise: f64,
    /// A vehicle's level turns: how many.
    pub drive: Option<f64>,
    /// A drive's tilt, degrees.
    pub tilt: f64,
    /// A drive writes its attitude.
    pub attitude: bool,
    /// A drive's motor field per ampere (writes the current too).
    pub motor_field: Option<[f64; 3]>,
    /// A drive's GPS course noise, degrees (writes the course too).
    pub course_noise: Option<f64>,
    /// The site's declination, degrees east, when a site was given (its field and
    /// inclination are then `field` and `inclination`).
    pub declination_deg: Option<f64>,
}

/// How `--stream` prints a sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StreamLine {
    /// MotionCal's `Raw:` line, the magnetometer in counts of 0.1 µT.
    Raw,
    /// MotionCal's `Uni:` line, the magnetometer in µT.
    Uni,
    /// `x,y,z`.
    Csv,
}

/// The `--truth` document.
#[derive(Serialize)]
struct Truth {
    field: f64,
    inclination_deg: f64,
    noise: f64,
    samples: usize,
    seed: u64,
    coverage: String,
    offset: [f64; 3],
    soft_iron: [[f64; 3]; 3],
    non_orthogonality: [[f64; 3]; 3],
    /// The whole distortion, raw = field · distortion · u + offset.
    distortion: Distortion,
    /// The calibration that undoes it exactly.
    calibration: Calibration,
    /// `[start, end)` ranges of the samples the faults made bad (0-based).
    bad: Vec<[usize; 2]>,
    /// Offset drift over the recording, multiple of the field along x.
    drift: f64,
    /// AR(1) correlation of the noise, slow wander of the field strength (RMS fraction, and
    /// its correlation time in samples), non-ellipsoidal distortion (fraction of the field)
    /// and quantisation step (0: none).
    correlation: f64,
    wander: f64,
    wander_time: f64,
    misfit: f64,
    quantum: f64,
    /// With --accelerometer: the magnetometer's axes into the accelerometer's (rows).
    #[serde(skip_serializing_if = "Option::is_none")]
    misalignment: Option<[[f64; 3]; 3]>,
    /// The site's declination, degrees east (with --lat, --lon).
    #[serde(skip_serializing_if = "Option::is_none")]
    declination_deg: Option<f64>,
}

/// What a drive writes beyond the IMU: the attitude, the current, the GPS course.
#[derive(Debug, Clone, Default)]
struct Extra {
    attitude: Option<Vec<UnitQuaternion<f64>>>,
    current: Option<Vec<f64>>,
    course: Option<Vec<f64>>,
}

/// A simulated recording, ready to be written.
#[derive(Debug, Clone)]
pub struct Simulated {
    /// The magnetometer's readings.
    pub readings: Vec<Vector3<f64>>,
    /// With an accelerometer (or a drive): its readings and the true heading, degrees.
    imu: Option<(Vec<Vector3<f64>>, Vec<f64>)>,
    /// A drive's further columns, when any was asked for.
    extra: Option<Extra>,
    /// Whether it is a vehicle's drive (which never streams).
    pub drive: bool,
    /// The `--truth` document, pretty JSON ending in a newline.
    pub truth: String,
    /// Decimals of the readings: seven significant digits of the field, like a real
    /// sensor's resolution and far finer than any noise worth simulating.
    decimals: usize,
}

fn rows(m: &Matrix3<f64>) -> [[f64; 3]; 3] {
    std::array::from_fn(|r| std::array::from_fn(|c| m[(r, c)]))
}

fn bad(flag: &str, m: String) -> Error {
    Error::input(flag, None, m)
}

/// Check the options and simulate: the first flag found wrong is the error.
pub fn simulate(o: &SimulateOptions) -> Result<Simulated, Error> {
    let coverage: Coverage = o.coverage.parse().map_err(|m: &str| bad("--coverage", m.to_string()))?;
    if !(o.field.is_finite() && o.field > 0.0) {
        return Err(bad("--field", "must be a positive number".into()));
    }
    if !(o.inclination.is_finite() && (-90.0..=90.0).contains(&o.inclination)) {
        return Err(bad(
            "--inclination",
            format!("must be between -90 and 90 degrees, got {}", o.inclination),
        ));
    }
    if !(o.noise.is_finite() && o.noise >= 0.0) {
        return Err(bad("--noise", "must be zero or positive".into()));
    }
    if o.samples == 0 {
        return Err(bad("--samples", "must be at least 1".into()));
    }
    // The distortion draws from its own stream so that it does not change with N.
    let mut parts = if o.random_distortion {
        random_distortion(&mut Random::new(o.seed ^ 0x6d61_6766_6974), o.field)
    } else {
        DistortionParts::none()
    };
    if let Some(offset) = o.offset {
        parts.offset = Vector3::from(offset);
    }
    if let Some([xx, yy, zz, xy, xz, yz]) = o.soft_iron {
        let k = Matrix3::new(xx, xy, xz, xy, yy, yz, xz, yz, zz);
        if Calibration::new(Vector3::zeros(), k, 1.0).is_err() {
            return Err(bad("--soft-iron", "must be symmetric positive definite".into()));
        }
        parts.soft_iron = k;
    }
    if let Some([a, b, c]) = o.non_orthogonality {
        if [a, b, c].iter().any(|x| x.abs() >= 45.0) {
            return Err(bad("--non-orthogonality", "angles must be under 45 degrees".into()));
        }
        parts.non_orthogonality = non_orthogonality(a, b, c);
    }
    let sim = Simulation {
        field: o.field,
        inclination_deg: o.inclination,
        parts,
        noise: o.noise,
        samples: o.samples,
        coverage,
        seed: o.seed,
        realism: realism(o)?,
    };
    let faults = faults(o)?;
    if !o.accelerometer && o.drive.is_none() && (o.misalignment.is_some() || o.axes.is_some()) {
        return Err(bad("--misalignment", "needs --accelerometer or --drive".into()));
    }
    let decimals = (6 - o.field.log10().floor() as i32).clamp(0, 17) as usize;
    if let Some(turns) = o.drive {
        return drive(o, sim.parts, turns, decimals);
    }
    let misalignment = if o.accelerometer { Some(misalignment(o)?) } else { None };
    if !(o.acc_noise.is_finite() && o.acc_noise >= 0.0) {
        return Err(bad("--acc-noise", "must be zero or positive".into()));
    }
    let imu = misalignment.map(|m| {
        crate::heading::Imu { magnetometer: sim, misalignment: m, gravity: 9.80665, acc_noise: o.acc_noise }
            .run()
    });
    let (mut out, imu) = match imu {
        Some(i) => (i.magnetometer, Some((i.acc, i.heading_deg))),
        None => (sim.run(), None),
    };
    // The faults draw from their own stream: the clean samples stay those of the seed.
    let bad_samples = faults.apply(&mut out.samples, &out.distortion, &mut Random::new(o.seed ^ 0x6661_756c));
    let mut bad: Vec<[usize; 2]> = Vec::new();
    for (i, &b) in bad_samples.iter().enumerate() {
        match bad.last_mut() {
            Some([_, end]) if b && *end == i => *end = i + 1,
            _ if b => bad.push([i, i + 1]),
            _ => {}
        }
    }
    let truth = Truth {
        field: o.field,
        inclination_deg: o.inclination,
        noise: o.noise,
        samples: o.samples,
        seed: o.seed,
        coverage: o.coverage.clone(),
        offset: parts.offset.into(),
        soft_iron: rows(&parts.soft_iron),
        non_orthogonality: rows(&parts.non_orthogonality),
        distortion: out.distortion,
        calibration: out.calibration,
        bad,
        drift: o.drift,
        correlation: o.correlation,
        wander: o.wander,
        wander_time: o.wander_time,
        misfit: o.misfit,
        quantum: o.quantum,
        misalignment: misalignment.as_ref().map(rows),
        declination_deg: o.declination_deg,
    };
    Ok(Simulated {
        readings: out.samples,
        imu,
        extra: None,
        drive: false,
        truth: serde_json::to_string_pretty(&truth).expect("plain data serialises") + "\n",
        decimals,
    })
}

impl Simulated {
    /// The table: `x,y,z`, or with an IMU the accelerometer and the true heading too, and a
    /// drive's further columns.
    pub fn write_table(&self, w: &mut dyn Write) -> std::io::Result<()> {
        let d = self.decimals;
        let Some((acc, heading)) = &self.imu else {
            writeln!(w, "x,y,z")?;
            for h in &self.readings {
                writeln!(w, "{:.*},{:.*},{:.*}", d, h.x, d, h.y, d, h.z)?;
            }
            return Ok(());
        };
        let mut header = "x,y,z,ax,ay,az,ref_heading_deg".to_string();
        if let Some(e) = &self.extra {
            if e.attitude.is_some() {
                header += ",q_w,q_x,q_y,q_z";
            }
            if e.current.is_some() {
                header += ",current_a";
            }
            if e.course.is_some() {
                header += ",gps_course_deg";
            }
        }
        writeln!(w, "{header}")?;
        for (k, ((h, a), r)) in self.readings.iter().zip(acc).zip(heading).enumerate() {
            write!(w, "{:.*},{:.*},{:.*},{:.5},{:.5},{:.5},{r:.4}", d, h.x, d, h.y, d, h.z, a.x, a.y, a.z)?;
            if let Some(e) = &self.extra {
                if let Some(q) = &e.attitude {
                    let q = q[k].quaternion();
                    write!(w, ",{:.7},{:.7},{:.7},{:.7}", q.w, q.i, q.j, q.k)?;
                }
                if let Some(c) = &e.current {
                    write!(w, ",{:.3}", c[k])?;
                }
                if let Some(c) = &e.course {
                    write!(w, ",{:.3}", c[k])?;
                }
            }
            writeln!(w)?;
        }
        Ok(())
    }

    /// The readings as a board prints them, a line at a time at `rate_hz` (0: as fast as
    /// `out` takes them), each flushed; the accelerometer and gyroscope fields of
    /// MotionCal's lines hold a level, still board. A reader that is gone (`magfit live
    /// --auto-stop` stopped) ends it without an error.
    pub fn stream(&self, format: StreamLine, rate_hz: f64, out: &mut dyn Write) -> Result<(), Error> {
        if !(rate_hz.is_finite() && rate_hz >= 0.0) {
            return Err(Error::input("--rate", None, "must be zero or positive".into()));
        }
        let period = (rate_hz > 0.0).then(|| std::time::Duration::from_secs_f64(1.0 / rate_hz));
        let start = std::time::Instant::now();
        for (k, h) in self.readings.iter().enumerate() {
            if writeln!(out, "{}", stream_line(h, format)).and_then(|_| out.flush()).is_err() {
                return Ok(());
            }
            if let Some(p) = period {
                let due = start + p * (k as u32 + 1);
                std::thread::sleep(due.saturating_duration_since(std::time::Instant::now()));
            }
        }
        Ok(())
    }
}

/// One reading as a board prints it.
pub fn stream_line(h: &Vector3<f64>, format: StreamLine) -> String {
    match format {
        StreamLine::Raw => {
            let c = h.map(|x| (x * 10.0).round() as i64);
            format!("Raw:0,0,8192,0,0,0,{},{},{}", c.x, c.y, c.z)
        }
        StreamLine::Uni => {
            format!("Uni:0.000,0.000,9.807,0.0000,0.0000,0.0000,{:.3},{:.3},{:.3}", h.x, h.y, h.z)
        }
        StreamLine::Csv => format!("{},{},{}", h.x, h.y, h.z),
    }
}

/// `--drive TURNS`: a vehicle's level turns ([`crate::vehicle`]), the readings, the
/// accelerometer and the true heading of the vehicle's forward axis; the truth has the
/// distortion and the compass's mounting.
fn drive(
    o: &SimulateOptions,
    parts: DistortionParts,
    turns: f64,
    decimals: usize,
) -> Result<Simulated, Error> {
    if !(turns.is_finite() && turns != 0.0 && turns.abs() <= 1000.0) {
        return Err(bad("--drive", format!("must be a number of turns, not zero, got {turns}")));
    }
    if !(o.tilt.is_finite() && (0.0..=45.0).contains(&o.tilt)) {
        return Err(bad("--tilt", format!("must be between 0 and 45 degrees, got {}", o.tilt)));
    }
    let mount = misalignment(o)?;
    let vehicle = crate::vehicle::Drive {
        samples: o.samples,
        turns,
        tilt_deg: o.tilt,
        noise: o.noise / o.field,
        acc_noise: o.acc_noise,
        inclination_deg: o.inclination,
        field: o.field,
        parts,
        mount,
        motor_field: Vector3::from(o.motor_field.unwrap_or([0.0; 3])),
        declination_deg: o.declination_deg.unwrap_or(0.0),
        course_noise_deg: o.course_noise.unwrap_or(0.0),
        seed: o.seed,
    };
    if !(vehicle.course_noise_deg.is_finite() && (0.0..=90.0).contains(&vehicle.course_noise_deg)) {
        return Err(bad(
            "--course-noise",
            format!("must be between 0 and 90 degrees, got {}", vehicle.course_noise_deg),
        ));
    }
    if !vehicle.motor_field.iter().all(|v| v.is_finite()) {
        return Err(bad("--motor-field", "must be three numbers".into()));
    }
    let driven = vehicle.run();
    let truth = serde_json::json!({
        "field": o.field,
        "inclination_deg": o.inclination,
        "noise": o.noise,
        "samples": o.samples,
        "seed": o.seed,
        "drive_turns": turns,
        "tilt_deg": o.tilt,
        "offset": [parts.offset.x, parts.offset.y, parts.offset.z],
        "soft_iron": rows(&parts.soft_iron),
        "non_orthogonality": rows(&parts.non_orthogonality),
        "distortion": parts.distortion(o.field),
        "misalignment": rows(&mount),
        "declination_deg": o.declination_deg,
        "motor_field": o.motor_field,
    });
    let extra = Extra {
        attitude: o.attitude.then(|| driven.attitude.clone()),
        current: o.motor_field.map(|_| driven.current.clone()),
        course: o.course_noise.map(|_| driven.course_deg.clone()),
    };
    let wanted = extra.attitude.is_some() || extra.current.is_some() || extra.course.is_some();
    Ok(Simulated {
        readings: driven.readings,
        imu: Some((driven.acc, driven.heading_deg)),
        extra: wanted.then_some(extra),
        drive: true,
        truth: serde_json::to_string_pretty(&truth).expect("plain data serialises") + "\n",
        decimals,
    })
}

/// `axes` then `misalignment`: the magnetometer's axes into the accelerometer's.
fn misalignment(o: &SimulateOptions) -> Result<Matrix3<f64>, Error> {
    let wiring = match &o.axes {
        Some(name) => magfit::heading::align::parse_axes(name).ok_or_else(|| {
            Error::input("--axes", None, format!("expected three signed axes like +y,+x,-z, got {name:?}"))
        })?,
        None => Matrix3::identity(),
    };
    let [r, p, y] = o.misalignment.unwrap_or([0.0; 3]);
    if [r, p, y].iter().any(|a| a.is_nan() || a.abs() > 180.0) {
        return Err(Error::input("--misalignment", None, "angles must be within ±180 degrees".into()));
    }
    let turn = magfit::nalgebra::Rotation3::from_euler_angles(r.to_radians(), p.to_radians(), y.to_radians());
    Ok(turn.into_inner() * wiring)
}

/// The realistic-residual options, checked.
fn realism(o: &SimulateOptions) -> Result<Realism, Error> {
    let bad = |flag: &str, m: &str| Error::input(flag, None, m.to_string());
    if !(0.0..1.0).contains(&o.correlation) {
        return Err(bad("--correlation", "must be at least 0 and below 1"));
    }
    if !(0.0..=0.5).contains(&o.misfit) {
        return Err(bad("--misfit", "must be between 0 and 0.5 (a fraction of the field)"));
    }
    if !(0.0..=0.5).contains(&o.wander) {
        return Err(bad("--wander", "must be between 0 and 0.5 (a fraction of the field)"));
    }
    if !(o.wander_time.is_finite() && o.wander_time >= 1.0) {
        return Err(bad("--wander-time", "must be at least 1 sample"));
    }
    if !(o.quantum.is_finite() && o.quantum >= 0.0) {
        return Err(bad("--quantum", "must be zero or positive"));
    }
    Ok(Realism {
        correlation: o.correlation,
        wander: o.wander,
        wander_time: o.wander_time,
        misfit: o.misfit,
        drift: 0.0,
        quantum: o.quantum,
    })
}

/// The fault options, checked.
fn faults(o: &SimulateOptions) -> Result<Faults, Error> {
    let bad = |flag: &str, m: &str| Error::input(flag, None, m.to_string());
    let share = |flag: &str, v: f64| {
        if (0.0..=1.0).contains(&v) {
            Ok(v)
        } else {
            Err(bad(flag, "must be a share between 0 and 1"))
        }
    };
    let disturbance = match &o.disturbance {
        None => None,
        Some(spec) => {
            let parts: Vec<&str> = spec.split(':').collect();
            let (Some(start), Some(len), Some(size)) = (
                parts.first().and_then(|p| p.parse::<usize>().ok()),
                parts.get(1).and_then(|p| p.parse::<usize>().ok()),
                parts.get(2).and_then(|p| p.parse::<f64>().ok()).filter(|s| s.is_finite() && *s > -1.0),
            ) else {
                return Err(bad("--disturbance", "expected START:LEN:SIZE, e.g. 2000:300:0.2"));
            };
            Some((start, len, size))
        }
    };
    if let Some(level) = o.saturate {
        if !(level.is_finite() && level > 0.0) {
            return Err(bad("--saturate", "must be a positive level"));
        }
    }
    if !o.drift.is_finite() {
        return Err(bad("--drift", "must be a finite number"));
    }
    Ok(Faults {
        outliers: share("--outliers", o.outliers)?,
        glitch: match o.glitch {
            None => None,
            Some(g) => Some((g, share("--glitch-share", o.glitch_share)?)),
        },
        disturbance,
        saturate: o.saturate,
        drift: o.drift,
    })
}
