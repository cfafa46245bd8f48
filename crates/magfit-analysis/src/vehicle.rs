//! `magfit fit|judge FILE --vehicle`: the level-turn calibration of a vehicle that cannot
//! tumble (core: `magfit::fit::planar`), with the accelerometer's tilt when there is one
//! and the site's field for what a level turn cannot see.

use crate::options::{AccelFlags, FieldFlags, GyroFlags, KnownField};
use crate::reading::Input;
use crate::Error as CliError;
use magfit::fit::planar::{fit_planar, PlanarOptions};
use magfit::judge::Verdict;
use magfit::nalgebra::Vector3;
use magfit_io::output::{PlanarAlignmentJson, PlanarJson, PlanarReport};
use magfit_io::Source;

/// The heading error a level-turn calibration is accepted at without `--max-heading-error`,
/// degrees RMS.
pub const DEFAULT_LIMIT_DEG: f64 = 2.0;

/// An arc of heading without a sample larger than this rejects the drive, degrees.
pub const GAP_LIMIT_DEG: f64 = 60.0;

/// A residual over this share of the horizontal field is no ellipse: a field that changed
/// under way, or a fit of too little of a circle.
pub const RESIDUAL_LIMIT: f64 = 0.1;

/// Turning less than this either way is "the same way every time", degrees.
const ONE_WAY_DEG: f64 = 90.0;

/// The downs of an accelerometer's readings (unit; `None` where it gave none).
pub fn downs_of(a: &crate::accel::Accelerometer) -> Vec<Option<magfit::nalgebra::Vector3<f64>>> {
    let sign = if a.reads == crate::options::AccelReads::Down { 1.0 } else { -1.0 };
    a.readings.iter().map(|r| r.and_then(|r| (r * sign).try_normalize(1e-12))).collect()
}

/// Whether the accelerometer stayed level and the readings lie near one plane: a drive,
/// not a tumble (nor readings that turned over while the accelerometer did not).
pub fn level_drive(a: &crate::accel::Accelerometer, samples: &magfit_io::input::Samples) -> bool {
    use magfit::fit::planar::{level_tilt_deg, thickness, LEVEL_DRIVE_THICKNESS, LEVEL_TILT_DEG};
    level_tilt_deg(&downs_of(a)).is_some_and(|t| t <= LEVEL_TILT_DEG)
        && thickness(&samples.points) <= LEVEL_DRIVE_THICKNESS
}

/// Why `fit` or `judge` takes the level-turn path by itself, if it does: an accelerometer
/// that stayed level beside readings near one plane, or readings on one plane without an
/// accelerometer. Never for standard input, which cannot be read again, nor for
/// `--sensor accel`.
pub fn chosen(
    acc: Option<&crate::accel::Accelerometer>,
    samples: &magfit_io::input::Samples,
    sensor_accel: bool,
    file: &Source,
) -> Option<&'static str> {
    if sensor_accel || file.is_stdin() {
        return None;
    }
    match acc {
        Some(a) => level_drive(a, samples).then_some("level accelerometer"),
        None => planar(samples).then_some("planar data"),
    }
}

/// `--heading-column` off the level-turn path: the error that says where it belongs.
pub fn no_deviation_here(heading_column: Option<&str>) -> Result<(), CliError> {
    match heading_column {
        Some(_) => Err(CliError::input(
            "--heading-column",
            None,
            "the deviation curve is made on the level-turn path, and this recording was turned over: \
             --vehicle for a vehicle's level turns"
                .into(),
        )),
        None => Ok(()),
    }
}

/// Whether readings without an accelerometer lie on one plane: enough of them for the
/// level-turn fit, and thin, in columns that were not a guess (three columns of something
/// else on a plane are no level turns).
pub fn planar(samples: &magfit_io::input::Samples) -> bool {
    use magfit::fit::planar::{thickness, LEVEL_THICKNESS, MIN_SAMPLES};
    !samples.column_note.contains("a guess among")
        && samples.points.len() >= MIN_SAMPLES
        && thickness(&samples.points) <= LEVEL_THICKNESS
}

/// What the vehicle path needs of `fit`'s or `judge`'s flags.
pub struct VehicleArgs<'a> {
    pub input: &'a Input,
    pub known: KnownField,
    pub field_flags: &'a FieldFlags,
    pub accel: &'a AccelFlags,
    pub gyro: &'a GyroFlags,
    pub max_heading_error: Option<f64>,
    /// `--heading-column`.
    pub heading_column: Option<&'a str>,
    /// `--heading-true`: that column is from true north.
    pub heading_true: bool,
    /// Why this path: `--vehicle`, an accelerometer that stayed level, or planar data.
    pub chosen_by: &'static str,
    /// `--mount`.
    pub mount: Option<&'a str>,
}

impl<'a> VehicleArgs<'a> {
    /// What the vehicle path takes of an analysis's options.
    pub fn of(options: &'a crate::options::Options, input: &'a Input, chosen_by: &'static str) -> Self {
        VehicleArgs {
            input,
            known: options.known,
            field_flags: &options.field_flags,
            accel: &options.accel,
            gyro: &options.gyro,
            max_heading_error: options.max_heading_error,
            heading_column: options.heading_column.as_deref(),
            heading_true: options.heading_true,
            chosen_by,
            mount: options.mount.as_deref(),
        }
    }
}

/// The level-turn calibration of the file, judged, and the input's units when known.
pub fn calibrate(args: &VehicleArgs<'_>) -> Result<(PlanarReport, Option<crate::options::Units>), CliError> {
    let samples = crate::reading::read_input(args.input)?;
    let file = &args.input.source;
    let acc = crate::accel::accelerometer(&samples, file, args.accel, Some(args.gyro))?;
    let downs: Option<Vec<_>> = acc.as_ref().map(downs_of);
    if let Some(tilt) = downs.as_deref().and_then(magfit::fit::planar::level_tilt_deg) {
        if tilt > magfit::fit::planar::LEVEL_TILT_DEG {
            return Err(CliError::input(
                &samples.source,
                None,
                format!(
                    "the accelerometer says the sensor was turned over ({tilt:.0}° from level at 95 % of the samples, more than {}°): these are not level turns; leave out --vehicle",
                    magfit::fit::planar::LEVEL_TILT_DEG
                ),
            ));
        }
    }
    let mut wmm = crate::site::site(&args.field_flags.site)?;
    let inclination =
        crate::site::inclination(args.field_flags)?.or(wmm.as_ref().map(|w| w.field.inclination_deg));
    let units = crate::units::units_of(args.field_flags.units, &samples).0;
    // The site's F in the input's units, when they are known.
    let site_field = match (&wmm, units.and_then(|u| u.gauss())) {
        (Some(w), Some(gauss)) => Some(w.field.field_nt * 1e-5 / gauss),
        _ => None,
    };
    let field = args.known.field.or(site_field);
    let mount = crate::options::mount(args.mount)?;
    let axis = |a: Vector3<f64>| mount.map_or(a, |m| m.matrix().transpose() * a);
    let (down, forward) = (axis(Vector3::z()), axis(Vector3::x()));
    let options = PlanarOptions {
        inclination_deg: inclination,
        field,
        down: mount.map(|_| down),
        ..Default::default()
    };
    let fit = fit_planar(&samples.points, downs.as_deref(), &options).map_err(|e| match e {
        // Said in turns: nothing of the 3-D path's "rotate the sensor".
        magfit::Error::Identical => CliError::input(
            &samples.source,
            None,
            "all samples are the same point: the vehicle did not turn; drive at least one full circle".into(),
        ),
        e => crate::reading::fit_error(&samples, e),
    })?;
    if let Some(w) = wmm.as_mut() {
        let _ = crate::site::site_lines(w, fit.calibration.field, units);
    }
    let limit = args.max_heading_error.unwrap_or(DEFAULT_LIMIT_DEG);
    if !(limit.is_finite() && limit > 0.0) {
        return Err(CliError::input(
            "--max-heading-error",
            None,
            "must be a positive number of degrees".into(),
        ));
    }
    let mut reasons = Vec::new();
    let mut verdict = Verdict::Accept;
    let predicted = fit.predicted_heading_error_deg;
    if fit.largest_gap_deg.is_nan() || fit.largest_gap_deg > GAP_LIMIT_DEG {
        verdict = Verdict::Reject;
        reasons.push(format!(
            "an arc of {:.0}° of heading has no sample: drive another full circle, slowly",
            fit.largest_gap_deg
        ));
    }
    if fit.residual_rms.is_nan() || fit.residual_rms > RESIDUAL_LIMIT {
        verdict = Verdict::Reject;
        reasons.push(format!(
            "the readings do not follow one ellipse (residual {:.1} % of the horizontal field): drive full \
             circles slowly, away from steel and running motors",
            fit.residual_rms * 100.0
        ));
    }
    if predicted.is_nan() || predicted > limit {
        verdict = Verdict::Reject;
        reasons.push(format!(
            "the predicted heading error {predicted:.2}° is over {limit}°: drive two more full circles, slowly \
             and as level as the ground allows"
        ));
    }
    if fit.down_from_gravity && fit.turned_deg.iter().any(|&t| t < ONE_WAY_DEG) {
        reasons.push(
            "every turn went the same way: turn the other way too, so that a lag or a field that follows \
             the motors shows"
                .into(),
        );
    }
    if inclination.is_none() {
        reasons.push(
            "no site: the offset along the turning axis assumes no vertical field, which tilts the heading \
             when the vehicle pitches or rolls; give --lat --lon (or --inclination)"
                .into(),
        );
    }
    // Without gravity the mounting decides which way is down; the dip the readings show says
    // whether it is right (when the hard iron along the axis is smaller than the vertical field).
    if let (false, Some(i)) = (fit.down_from_gravity, inclination) {
        if let Some(why) = mirrored(&samples.points, &fit.down, i, mount) {
            verdict = Verdict::Reject;
            reasons.push(why);
        }
    }
    if !fit.down_from_gravity {
        reasons.push(
            "no accelerometer: the turning axis is the data's plane and the heading holds only level".into(),
        );
    }
    if verdict == Verdict::Accept && reasons.is_empty() {
        reasons.push(format!("the level turns determine the heading to {predicted:.2}° (limit {limit}°)"));
    }
    let mut estimated: Vec<String> =
        ["offset in the plane of turning", "scale and skew in the plane"].map(String::from).to_vec();
    let mut assumed = Vec::new();
    if fit.down_from_gravity {
        estimated.push("the axes' coupling and the magnetometer's rotation on the accelerometer (from the pitch and roll)".into());
    } else {
        assumed.push(match mount {
            Some(m) => format!("the turning axis: the data's plane, down as --mount {} has it", m.name),
            None => "the turning axis: the data's plane, the sensor's axis nearest it down (a north-east-down body frame)"
                .to_string(),
        });
    }
    assumed.push(match (inclination, field) {
        (Some(i), _) => {
            format!("the offset along the turning axis: from the vertical field at inclination {i:.2}°")
        }
        (None, _) => "the offset along the turning axis: no vertical field".into(),
    });
    assumed.push("the scale along the turning axis: the plane's".into());
    assumed.push(match (field, inclination) {
        (Some(f), Some(_)) => format!("the field's strength: {}", magfit_io::output::sig(f)),
        (Some(f), None) => {
            format!(
                "the horizontal field's strength: {} (no inclination to give the vertical)",
                magfit_io::output::sig(f)
            )
        }
        (None, _) => "the field's strength: none (determinant 1)".into(),
    });
    // A reference from true north (a GPS course) less the declination is from magnetic north.
    let declination = match (args.heading_true, &wmm) {
        (false, _) => 0.0,
        (true, Some(w)) => w.field.declination_deg,
        (true, None) => {
            return Err(CliError::input(
                "--heading-true",
                None,
                "a heading from true north needs the site's declination: give --lat --lon".into(),
            ))
        }
    };
    let deviation = match args.heading_column {
        Some(name) => Some(deviation(&samples, file, name, &fit, downs.as_deref(), declination, &forward)?),
        None => None,
    };
    let rows = |m: &magfit::nalgebra::Matrix3<f64>| -> [[f64; 3]; 3] {
        core::array::from_fn(|i| core::array::from_fn(|j| m[(i, j)]))
    };
    let c = &fit.calibration;
    let report = PlanarReport {
        source: samples.source.clone(),
        columns: samples.columns.clone(),
        samples: fit.samples,
        offset: [c.offset.x, c.offset.y, c.offset.z],
        matrix: rows(&c.matrix),
        field: c.field,
        verdict,
        reasons,
        predicted_heading_error_deg: predicted,
        planar: PlanarJson {
            chosen_by: args.chosen_by.into(),
            mount: mount.map(|m| magfit_io::output::RotationJson { number: m.number, name: m.name.into() }),
            estimated,
            assumed,
            tilt_deg: fit.tilt_deg,
            down: [fit.down.x, fit.down.y, fit.down.z],
            down_from_gravity: fit.down_from_gravity,
            accelerometer: acc.as_ref().map(|a| a.columns.clone()),
            largest_gap_deg: fit.largest_gap_deg,
            turned_deg: fit.turned_deg,
            residual_rms: fit.residual_rms,
            halves_chi2: fit.halves_chi2,
            alignment: PlanarAlignmentJson {
                matrix: rows(&fit.alignment),
                angle_deg: fit.alignment_deg,
                tilt_uncertainty_deg: 2.0 * fit.alignment_tilt_sd_deg,
                yaw_uncertainty_deg: 2.0 * fit.alignment_yaw_sd_deg,
            },
        },
        wmm,
        deviation,
        accelerometer: acc.map(|a| magfit_io::output::AccelerometerJson {
            gravity: magfit::heading::still::gravity(
                &a.readings
                    .iter()
                    .map(|r| r.unwrap_or(magfit::nalgebra::Vector3::repeat(f64::NAN)))
                    .collect::<Vec<_>>(),
            )
            .unwrap_or(0.0),
            still: a.readings.iter().filter(|r| r.is_some()).count(),
            reads: if a.reads == crate::options::AccelReads::Down { "down" } else { "up" }.into(),
            columns: a.columns,
            calibration: a.calibration,
        }),
    };
    Ok((report, units))
}

/// Why the level readings say the compass is the other way up from the mounting assumed
/// (`None`: they do not). Turning level, a reading's component along the axis taken as down
/// is the field's vertical, `H·tan I` for a horizontal field `H` at inclination `I`, plus
/// the hard iron along it: a mean of the opposite sign, at least half as large, is a
/// compass whose z points the other way. Near the equator (|I| < 11°) nothing is said.
fn mirrored(
    points: &[Vector3<f64>],
    down: &Vector3<f64>,
    inclination_deg: f64,
    mount: Option<&magfit::heading::rotation::StandardRotation>,
) -> Option<String> {
    let tan_i = libm::tan(inclination_deg.to_radians());
    if tan_i.abs() < 0.2 || points.is_empty() {
        return None;
    }
    let n = points.len() as f64;
    let mean = points.iter().sum::<Vector3<f64>>() / n;
    let vertical = mean.dot(down);
    let horizontal =
        (points.iter().map(|p| (p - mean - down * (p - mean).dot(down)).norm_squared()).sum::<f64>() / n)
            .sqrt();
    let expected = horizontal * tan_i;
    if vertical * expected >= 0.0 || vertical.abs() < 0.5 * expected.abs() {
        return None;
    }
    let assumed = mount.unwrap_or(&magfit::heading::rotation::STANDARD[0]);
    let fix = magfit::heading::rotation::flipped(assumed);
    Some(format!(
        "the readings' vertical field, {} along the axis taken as down ({:+.2}, {:+.2}, {:+.2} of the sensor), points {} where \
         the site's points {} (about {} at inclination {inclination_deg:.1}°): the compass is mounted the other way up \
         (or a hard iron along that axis outweighs the field), and its heading would be mirrored; pass --mount {}",
        magfit_io::output::sig(vertical),
        down.x,
        down.y,
        down.z,
        if vertical > 0.0 { "down" } else { "up" },
        if expected > 0.0 { "down" } else { "up" },
        magfit_io::output::sig(expected.abs()),
        fix.name
    ))
}

/// The compass's heading of +x at every sample (tilt-compensated with the sample's down,
/// else the turning axis) against the column `name`: the deviation curve and its card.
fn deviation(
    samples: &magfit_io::input::Samples,
    file: &Source,
    name: &str,
    fit: &magfit::fit::planar::PlanarFit,
    downs: Option<&[Option<magfit::nalgebra::Vector3<f64>>]>,
    declination: f64,
    forward: &Vector3<f64>,
) -> Result<magfit_io::output::DeviationJson, CliError> {
    let column = magfit_io::input::Column::Name(name.to_string());
    let reference = magfit_io::input::read_columns(samples, file, &[column])?.remove(0);
    let compass: Vec<f64> = samples
        .points
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let down = downs.and_then(|d| d[i]).unwrap_or(fit.down);
            let m = fit.alignment * fit.calibration.apply(p);
            magfit::heading::heading(&down, &m, forward).unwrap_or(f64::NAN)
        })
        .collect();
    let reference: Vec<f64> = reference.iter().map(|r| r.map_or(f64::NAN, |r| r - declination)).collect();
    let curve = magfit::heading::deviation::fit_deviation(&compass, &reference)
        .map_err(|e| CliError::input(&samples.source, None, format!("--heading-column {name}: {e}")))?;
    Ok(magfit_io::output::DeviationJson {
        column: name.to_string(),
        coefficients_deg: curve.coefficients,
        residual_rms_deg: curve.residual_rms_deg,
        before_rms_deg: curve.before_rms_deg,
        pairs: curve.pairs,
        card: (0..12).map(|k| [k as f64 * 30.0, curve.at(k as f64 * 30.0)]).collect(),
    })
}
