use crate::args::{GlitchArg, SimulateArgs};
use crate::error::CliError;
use magfit::nalgebra::{Matrix3, Vector3};
use magfit::{Calibration, Distortion};
use magfit_lab::sim::{
    non_orthogonality, random_distortion, Coverage, DistortionParts, Faults, Glitch, Random, Simulation,
};
use serde::Serialize;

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

fn rows(m: &Matrix3<f64>) -> [[f64; 3]; 3] {
    std::array::from_fn(|r| std::array::from_fn(|c| m[(r, c)]))
}

pub fn run(args: &SimulateArgs) -> Result<String, CliError> {
    let bad = |flag: &str, m: String| CliError::input(flag, None, m);
    // A site gives the field (µT) and its inclination.
    let wmm = super::site(&args.site)?;
    let (field, inclination) = wmm
        .as_ref()
        .map_or((args.field, args.inclination), |w| (w.field.field_nt / 1000.0, w.field.inclination_deg));
    let args = &SimulateArgs { field, inclination, ..args.clone() };
    let coverage: Coverage = args.coverage.parse().map_err(|m: &str| bad("--coverage", m.to_string()))?;
    if !(args.field.is_finite() && args.field > 0.0) {
        return Err(bad("--field", "must be a positive number".into()));
    }
    if !(args.inclination.is_finite() && (-90.0..=90.0).contains(&args.inclination)) {
        return Err(bad(
            "--inclination",
            format!("must be between -90 and 90 degrees, got {}", args.inclination),
        ));
    }
    if !(args.noise.is_finite() && args.noise >= 0.0) {
        return Err(bad("--noise", "must be zero or positive".into()));
    }
    if args.samples == 0 {
        return Err(bad("--samples", "must be at least 1".into()));
    }
    // The distortion draws from its own stream so that it does not change with N.
    let mut parts = if args.random_distortion {
        random_distortion(&mut Random::new(args.seed ^ 0x6d61_6766_6974), args.field)
    } else {
        DistortionParts::none()
    };
    if let Some(o) = args.offset {
        parts.offset = Vector3::from(o);
    }
    if let Some([xx, yy, zz, xy, xz, yz]) = args.soft_iron {
        let k = Matrix3::new(xx, xy, xz, xy, yy, yz, xz, yz, zz);
        if Calibration::new(Vector3::zeros(), k, 1.0).is_err() {
            return Err(bad("--soft-iron", "must be symmetric positive definite".into()));
        }
        parts.soft_iron = k;
    }
    if let Some([a, b, c]) = args.non_orthogonality {
        if [a, b, c].iter().any(|x| x.abs() >= 45.0) {
            return Err(bad("--non-orthogonality", "angles must be under 45 degrees".into()));
        }
        parts.non_orthogonality = non_orthogonality(a, b, c);
    }
    let sim = Simulation {
        field: args.field,
        inclination_deg: args.inclination,
        parts,
        noise: args.noise,
        samples: args.samples,
        coverage,
        seed: args.seed,
        realism: realism(args)?,
    };
    let faults = faults(args)?;
    if !args.accelerometer && args.drive.is_none() && (args.misalignment.is_some() || args.axes.is_some()) {
        return Err(bad("--misalignment", "needs --accelerometer or --drive".into()));
    }
    if let Some(turns) = args.drive {
        return drive(args, sim.parts, turns, wmm.as_ref().map(|w| w.field.declination_deg));
    }
    let misalignment = if args.accelerometer { Some(misalignment(args)?) } else { None };
    if !(args.acc_noise.is_finite() && args.acc_noise >= 0.0) {
        return Err(bad("--acc-noise", "must be zero or positive".into()));
    }
    let imu = misalignment.map(|m| {
        magfit_lab::heading::Imu {
            magnetometer: sim,
            misalignment: m,
            gravity: 9.80665,
            acc_noise: args.acc_noise,
        }
        .run()
    });
    let (mut out, acc) = match imu {
        Some(i) => (i.magnetometer, Some((i.acc, i.heading_deg))),
        None => (sim.run(), None),
    };
    // The faults draw from their own stream: the clean samples stay those of the seed.
    let bad_samples =
        faults.apply(&mut out.samples, &out.distortion, &mut Random::new(args.seed ^ 0x6661_756c));
    let mut bad: Vec<[usize; 2]> = Vec::new();
    for (i, &b) in bad_samples.iter().enumerate() {
        match bad.last_mut() {
            Some([_, end]) if b && *end == i => *end = i + 1,
            _ if b => bad.push([i, i + 1]),
            _ => {}
        }
    }
    if let Some(path) = &args.truth {
        let truth = Truth {
            field: args.field,
            inclination_deg: args.inclination,
            noise: args.noise,
            samples: args.samples,
            seed: args.seed,
            coverage: args.coverage.clone(),
            offset: parts.offset.into(),
            soft_iron: rows(&parts.soft_iron),
            non_orthogonality: rows(&parts.non_orthogonality),
            distortion: out.distortion,
            calibration: out.calibration,
            bad,
            drift: args.drift,
            correlation: args.correlation,
            wander: args.wander,
            wander_time: args.wander_time,
            misfit: args.misfit,
            quantum: args.quantum,
            misalignment: misalignment.as_ref().map(rows),
            declination_deg: wmm.as_ref().map(|w| w.field.declination_deg),
        };
        let json = serde_json::to_string_pretty(&truth).expect("plain data serialises") + "\n";
        super::write_file(path, &json)?;
    }
    // Seven significant digits of the field, like a real sensor's resolution and far finer
    // than any noise worth simulating.
    let decimals = (6 - args.field.log10().floor() as i32).clamp(0, 17) as usize;
    if args.stream {
        return stream_lines(args, &out.samples).map(|_| String::new());
    }
    super::stream(args.output.as_deref(), |w| {
        match &acc {
            None => {
                writeln!(w, "x,y,z")?;
                for h in &out.samples {
                    writeln!(w, "{:.*},{:.*},{:.*}", decimals, h.x, decimals, h.y, decimals, h.z)?;
                }
            }
            Some((acc, heading)) => write_imu(w, &out.samples, acc, heading, decimals)?,
        }
        Ok(())
    })?;
    Ok(String::new())
}

/// The magnetometer, the accelerometer and the true heading, a row each.
fn write_imu(
    w: &mut dyn std::io::Write,
    readings: &[Vector3<f64>],
    acc: &[Vector3<f64>],
    heading: &[f64],
    decimals: usize,
) -> std::io::Result<()> {
    write_drive(w, readings, acc, heading, decimals, None)
}

/// What a drive writes beyond the IMU: the attitude, the current, the GPS course.
struct Extra<'a> {
    attitude: Option<&'a [magfit::nalgebra::UnitQuaternion<f64>]>,
    current: Option<&'a [f64]>,
    course: Option<&'a [f64]>,
}

fn write_drive(
    w: &mut dyn std::io::Write,
    readings: &[Vector3<f64>],
    acc: &[Vector3<f64>],
    heading: &[f64],
    decimals: usize,
    extra: Option<&Extra<'_>>,
) -> std::io::Result<()> {
    let mut header = "x,y,z,ax,ay,az,ref_heading_deg".to_string();
    if let Some(e) = extra {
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
    for (k, ((h, a), r)) in readings.iter().zip(acc).zip(heading).enumerate() {
        write!(
            w,
            "{:.*},{:.*},{:.*},{:.5},{:.5},{:.5},{r:.4}",
            decimals, h.x, decimals, h.y, decimals, h.z, a.x, a.y, a.z
        )?;
        if let Some(e) = extra {
            if let Some(q) = e.attitude {
                let q = q[k].quaternion();
                write!(w, ",{:.7},{:.7},{:.7},{:.7}", q.w, q.i, q.j, q.k)?;
            }
            if let Some(c) = e.current {
                write!(w, ",{:.3}", c[k])?;
            }
            if let Some(c) = e.course {
                write!(w, ",{:.3}", c[k])?;
            }
        }
        writeln!(w)?;
    }
    Ok(())
}

/// `--drive TURNS`: a vehicle's level turns (`magfit_lab::vehicle`), the readings, the
/// accelerometer and the true heading of the vehicle's forward axis; the truth has the
/// distortion and the compass's mounting.
fn drive(
    args: &SimulateArgs,
    parts: DistortionParts,
    turns: f64,
    declination: Option<f64>,
) -> Result<String, CliError> {
    let bad = |flag: &str, m: String| CliError::input(flag, None, m);
    if !(turns.is_finite() && turns != 0.0 && turns.abs() <= 1000.0) {
        return Err(bad("--drive", format!("must be a number of turns, not zero, got {turns}")));
    }
    if !(args.tilt.is_finite() && (0.0..=45.0).contains(&args.tilt)) {
        return Err(bad("--tilt", format!("must be between 0 and 45 degrees, got {}", args.tilt)));
    }
    let mount = misalignment(args)?;
    let vehicle = magfit_lab::vehicle::Drive {
        samples: args.samples,
        turns,
        tilt_deg: args.tilt,
        noise: args.noise / args.field,
        acc_noise: args.acc_noise,
        inclination_deg: args.inclination,
        field: args.field,
        parts,
        mount,
        motor_field: Vector3::from(args.motor_field.unwrap_or([0.0; 3])),
        declination_deg: declination.unwrap_or(0.0),
        course_noise_deg: args.course_noise.unwrap_or(0.0),
        seed: args.seed,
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
    if let Some(path) = &args.truth {
        let distortion = parts.distortion(args.field);
        let truth = serde_json::json!({
            "field": args.field,
            "inclination_deg": args.inclination,
            "noise": args.noise,
            "samples": args.samples,
            "seed": args.seed,
            "drive_turns": turns,
            "tilt_deg": args.tilt,
            "offset": [parts.offset.x, parts.offset.y, parts.offset.z],
            "soft_iron": rows(&parts.soft_iron),
            "non_orthogonality": rows(&parts.non_orthogonality),
            "distortion": distortion,
            "misalignment": rows(&mount),
            "declination_deg": declination,
            "motor_field": args.motor_field,
        });
        super::write_file(
            path,
            &(serde_json::to_string_pretty(&truth).expect("plain data serialises") + "\n"),
        )?;
    }
    let decimals = (6 - args.field.log10().floor() as i32).clamp(0, 17) as usize;
    let extra = Extra {
        attitude: args.attitude.then_some(&driven.attitude[..]),
        current: args.motor_field.map(|_| &driven.current[..]),
        course: args.course_noise.map(|_| &driven.course_deg[..]),
    };
    let wanted = extra.attitude.is_some() || extra.current.is_some() || extra.course.is_some();
    super::stream(args.output.as_deref(), |w| {
        write_drive(w, &driven.readings, &driven.acc, &driven.heading_deg, decimals, wanted.then_some(&extra))
    })?;
    Ok(String::new())
}

/// `--axes` then `--misalignment`: the magnetometer's axes into the accelerometer's.
fn misalignment(args: &SimulateArgs) -> Result<Matrix3<f64>, CliError> {
    let wiring = match &args.axes {
        Some(name) => magfit::heading::align::parse_axes(name).ok_or_else(|| {
            CliError::input("--axes", None, format!("expected three signed axes like +y,+x,-z, got {name:?}"))
        })?,
        None => Matrix3::identity(),
    };
    let [r, p, y] = args.misalignment.unwrap_or([0.0; 3]);
    if [r, p, y].iter().any(|a| a.is_nan() || a.abs() > 180.0) {
        return Err(CliError::input("--misalignment", None, "angles must be within ±180 degrees".into()));
    }
    let turn = magfit::nalgebra::Rotation3::from_euler_angles(r.to_radians(), p.to_radians(), y.to_radians());
    Ok(turn.into_inner() * wiring)
}

/// The samples as a board prints them, a line at a time at `--rate`, each flushed; the
/// accelerometer and gyroscope fields of MotionCal's lines hold a level, still board.
fn stream_lines(args: &SimulateArgs, samples: &[Vector3<f64>]) -> Result<(), CliError> {
    use crate::args::StreamLines;
    use std::io::Write;
    if !(args.rate.is_finite() && args.rate >= 0.0) {
        return Err(CliError::input("--rate", None, "must be zero or positive".into()));
    }
    let period = (args.rate > 0.0).then(|| std::time::Duration::from_secs_f64(1.0 / args.rate));
    let start = std::time::Instant::now();
    let mut out = std::io::stdout().lock();
    for (k, h) in samples.iter().enumerate() {
        let line = match args.line_format {
            StreamLines::Raw => {
                let c = h.map(|x| (x * 10.0).round() as i64);
                format!("Raw:0,0,8192,0,0,0,{},{},{}", c.x, c.y, c.z)
            }
            StreamLines::Uni => {
                format!("Uni:0.000,0.000,9.807,0.0000,0.0000,0.0000,{:.3},{:.3},{:.3}", h.x, h.y, h.z)
            }
            StreamLines::Csv => format!("{},{},{}", h.x, h.y, h.z),
        };
        if writeln!(out, "{line}").and_then(|_| out.flush()).is_err() {
            // The reader is done (`magfit live --auto-stop`): not an error.
            return Ok(());
        }
        if let Some(p) = period {
            let due = start + p * (k as u32 + 1);
            std::thread::sleep(due.saturating_duration_since(std::time::Instant::now()));
        }
    }
    Ok(())
}

/// The realistic-residual flags, checked.
fn realism(args: &SimulateArgs) -> Result<magfit_lab::sim::Realism, CliError> {
    let bad = |flag: &str, m: &str| CliError::input(flag, None, m.to_string());
    if !(0.0..1.0).contains(&args.correlation) {
        return Err(bad("--correlation", "must be at least 0 and below 1"));
    }
    if !(0.0..=0.5).contains(&args.misfit) {
        return Err(bad("--misfit", "must be between 0 and 0.5 (a fraction of the field)"));
    }
    if !(0.0..=0.5).contains(&args.wander) {
        return Err(bad("--wander", "must be between 0 and 0.5 (a fraction of the field)"));
    }
    if !(args.wander_time.is_finite() && args.wander_time >= 1.0) {
        return Err(bad("--wander-time", "must be at least 1 sample"));
    }
    if !(args.quantum.is_finite() && args.quantum >= 0.0) {
        return Err(bad("--quantum", "must be zero or positive"));
    }
    Ok(magfit_lab::sim::Realism {
        correlation: args.correlation,
        wander: args.wander,
        wander_time: args.wander_time,
        misfit: args.misfit,
        drift: 0.0,
        quantum: args.quantum,
    })
}

/// The fault flags, checked.
fn faults(args: &SimulateArgs) -> Result<Faults, CliError> {
    let bad = |flag: &str, m: &str| CliError::input(flag, None, m.to_string());
    let share = |flag: &str, v: f64| {
        if (0.0..=1.0).contains(&v) {
            Ok(v)
        } else {
            Err(bad(flag, "must be a share between 0 and 1"))
        }
    };
    let disturbance = match &args.disturbance {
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
    if let Some(level) = args.saturate {
        if !(level.is_finite() && level > 0.0) {
            return Err(bad("--saturate", "must be a positive level"));
        }
    }
    if !args.drift.is_finite() {
        return Err(bad("--drift", "must be a finite number"));
    }
    Ok(Faults {
        outliers: share("--outliers", args.outliers)?,
        glitch: match args.glitch {
            None => None,
            Some(g) => Some((
                match g {
                    GlitchArg::Zeros => Glitch::Zeros,
                    GlitchArg::Stuck => Glitch::Stuck,
                    GlitchArg::Overflow => Glitch::Overflow,
                },
                share("--glitch-share", args.glitch_share)?,
            )),
        },
        disturbance,
        saturate: args.saturate,
        drift: args.drift,
    })
}
