//! `magfit fit FILE --attitude`: the calibration against the field the vehicle's own
//! attitude says the compass should have read (core: `magfit::fit::attitude`), the World
//! Magnetic Model's at the site turned into the body frame.

use crate::options::Options;
use crate::reading::Input;
use crate::Error as CliError;
use magfit::fit::attitude::{fit_attitude, AttitudeModel, AttitudeOptions};
use magfit::judge::Verdict;
use magfit::nalgebra::{UnitQuaternion, Vector3};
use magfit_io::input::{self, Column};
use magfit_io::output::{
    AttitudeJson, AttitudeReport, MotorJson, ParameterJson, RotationCandidateJson, RotationJson,
};

/// The attitude's columns, as the log readers write them.
pub const ATTITUDE_COLUMNS: [&str; 4] = ["q_w", "q_x", "q_y", "q_z"];

/// A residual over this share of the field is no calibration: the attitude and the compass
/// disagree (a wrong lag, a yaw the compass itself steered, iron that moved).
pub const RESIDUAL_LIMIT: f64 = 0.1;

/// Fewer readings than this are too few to determine soft iron beside the offsets and the
/// motor term in most flights: the advice asks for a faster log.
pub const FEW_READINGS: usize = 300;

/// The rotation search is clear when the runner-up's residual is at least this many times
/// the best's (ArduPilot's MAGFit asks the same).
pub const ROTATION_MARGIN: f64 = 2.0;

/// The column named `name` (any case), if the header has one.
fn has(samples: &input::Samples, name: &str) -> bool {
    samples
        .layout
        .header
        .as_ref()
        .is_some_and(|h| h.iter().any(|n| n.trim_matches('"').eq_ignore_ascii_case(name)))
}

/// The mean of a column's values, where it has them.
fn mean(values: &[Option<f64>]) -> Option<f64> {
    let v: Vec<f64> = values.iter().flatten().copied().filter(|v| v.is_finite()).collect();
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

/// Why a recording takes the attitude-aided path (`None`: it does not), for fit and judge
/// alike: `--attitude`; else, for the magnetometer, a file (not standard input) with the
/// attitude's columns, the site (its positions, or `--lat --lon`) and readings in a unit
/// of the field, unless `--no-attitude`.
pub fn chosen(args: &Options, file: &Input, samples: &input::Samples) -> Option<&'static str> {
    if args.attitude {
        return Some("--attitude");
    }
    if args.sensor == crate::options::Sensor::Accel {
        return None;
    }
    let flags = &args.field_flags.site;
    let site =
        (flags.lat.is_some() && flags.lon.is_some()) || (has(samples, "lat_deg") && has(samples, "lon_deg"));
    let unit = crate::units::units_of(args.field_flags.units, samples).0.is_some_and(|u| u.gauss().is_some());
    let attitude = ATTITUDE_COLUMNS.iter().all(|c| has(samples, c));
    (!args.no_attitude && !file.is_stdin() && attitude && site && unit).then_some(CHOSEN)
}

/// [`AttitudeJson::chosen_by`] when the log chose the path.
pub const CHOSEN: &str = "the log's attitude and site";

/// The attitude-aided calibration of `samples`, read from `file`, and Gauss per input unit;
/// `chosen_by` says why (`--attitude`, or [`CHOSEN`]).
pub fn run(
    args: &Options,
    file: &Input,
    samples: input::Samples,
    chosen_by: &str,
) -> Result<(AttitudeReport, f64), CliError> {
    let source = samples.source.clone();
    if file.is_stdin() {
        return Err(CliError::input(
            &source,
            None,
            "--attitude reads the file's attitude columns beside the readings, which standard input cannot give \
             twice: name the file"
                .into(),
        ));
    }
    if !ATTITUDE_COLUMNS.iter().all(|c| has(&samples, c)) {
        return Err(CliError::input(
            &source,
            None,
            "--attitude needs the vehicle's attitude in columns q_w, q_x, q_y, q_z (body forward-right-down to \
             north-east-down), as magfit reads a PX4 log's vehicle_attitude or an ArduPilot log's ATT"
                .into(),
        ));
    }
    let units = crate::units::units_of(args.field_flags.units, &samples).0;
    let Some(gauss) = units.and_then(|u| u.gauss()) else {
        return Err(CliError::input(
            "--units",
            None,
            "--attitude compares the readings with the site's field: say the input's units, e.g. --units uT"
                .into(),
        ));
    };
    let mut wanted: Vec<Column> = ATTITUDE_COLUMNS.iter().map(|c| Column::Name(c.to_string())).collect();
    let optional = ["lat_deg", "lon_deg", "alt_m", "current_a", "utc_s"];
    let present: Vec<&str> = optional.iter().copied().filter(|c| has(&samples, c)).collect();
    wanted.extend(present.iter().map(|c| Column::Name(c.to_string())));
    let table = input::read_columns(&samples, &file.source, &wanted)?;
    if table[0].len() != samples.points.len() {
        return Err(CliError::input(
            &source,
            None,
            "the attitude's rows and the readings' do not pair up".into(),
        ));
    }
    let column = |name: &str| present.iter().position(|c| *c == name).map(|k| &table[4 + k]);
    // The site: the flags, else the log's positions; the date: the flag, else the GPS's.
    let mut site = args.field_flags.site.clone();
    let site_from = match (
        site.lat,
        column("lat_deg").and_then(|c| mean(c)),
        column("lon_deg").and_then(|c| mean(c)),
    ) {
        (Some(_), _, _) => "--lat --lon",
        (None, Some(lat), Some(lon)) => {
            site.lat = Some(lat);
            site.lon = Some(lon);
            site.alt = site.alt.or(column("alt_m").and_then(|c| mean(c)));
            "the log's positions"
        }
        _ => return Err(CliError::input(
            &source,
            None,
            "--attitude needs the site for the field the compass should read: --lat --lon (the file has no \
                 lat_deg, lon_deg)"
                .into(),
        )),
    };
    if site.date.is_none() {
        if let Some(utc) = column("utc_s").and_then(|c| mean(c)).filter(|u| *u > 0.0) {
            site.date = Some(crate::site::date_text(utc as u64));
        }
    }
    let wmm = crate::site::site(&site)?.expect("the site has a latitude and a longitude");
    let f = &wmm.field;
    let (i, d) = (f.inclination_deg.to_radians(), f.declination_deg.to_radians());
    let (cos, sin) = (libm::cos, libm::sin);
    let field = Vector3::new(cos(i) * cos(d), cos(i) * sin(d), sin(i)) * (f.field_nt * 1e-5 / gauss);
    // The rows with an attitude (and a current, when the column is there).
    let current_column = column("current_a");
    let mut readings = Vec::new();
    let mut attitudes: Vec<UnitQuaternion<f64>> = Vec::new();
    let mut current = Vec::new();
    for (k, point) in samples.points.iter().enumerate() {
        let Some(q) = crate::reading::rotation(table[0][k], table[1][k], table[2][k], table[3][k]) else {
            continue;
        };
        let c = current_column.map(|c| c[k]);
        if c.is_some_and(|c| c.is_none()) {
            continue;
        }
        readings.push(*point);
        attitudes.push(q);
        current.push(c.flatten().unwrap_or(0.0));
    }
    let motor = current_column.is_some() && current.iter().any(|&c| c != current[0]);
    let options = AttitudeOptions { model: args.attitude_model.map(|m| m.model()), rotation: None };
    let fit = fit_attitude(&readings, &attitudes, &field, motor.then_some(&current[..]), &options).map_err(|e| {
        match e {
            magfit::Error::Unreferenced { paired } => CliError::input(
                &source,
                None,
                format!(
                    "too few samples with the vehicle's attitude beside them: the attitude-aided fit needs at least {}, \
                     got {paired}",
                    magfit::fit::attitude::MIN_SAMPLES
                ),
            ),
            e => crate::reading::fit_error(&samples, e),
        }
    })?;
    let limit = args.max_heading_error.unwrap_or(crate::vehicle::DEFAULT_LIMIT_DEG);
    if !(limit.is_finite() && limit > 0.0) {
        return Err(CliError::input(
            "--max-heading-error",
            None,
            format!("must be a positive number of degrees, got {limit}"),
        ));
    }
    // A vehicle that cannot bank is told so, not told to bank: 95 % of its attitudes within
    // the level-turn path's 20° of level.
    let mut tilts: Vec<f64> =
        attitudes.iter().map(|q| (q * Vector3::z()).angle(&Vector3::z()).to_degrees()).collect();
    tilts.sort_by(f64::total_cmp);
    let tilt = tilts[(tilts.len() * 95 / 100).min(tilts.len() - 1)];
    let more = match tilt <= magfit::fit::planar::LEVEL_TILT_DEG {
        true => format!(
            "the vehicle stayed within {tilt:.0}° of level, where no attitude shows the vertical soft iron: for a \
             vehicle that cannot bank, --vehicle fits its level turns and says what it assumes"
        ),
        false => "bank and pitch to ±30° through every heading".to_string(),
    };
    let mut reasons = Vec::new();
    // A date outside the models: the declination's drift since is an error of the heading too.
    let drift = wmm.field.declination_drift_deg.unwrap_or(0.0);
    let predicted = fit.predicted_heading_error_deg.hypot(drift);
    if predicted.is_nan() || predicted > limit {
        let shown = if predicted <= 90.0 { format!("{predicted:.2}°") } else { "more than 90°".into() };
        reasons.push(match fit.heading_residual_deg > fit.heading_uncertainty_deg {
            // What the model leaves, not what the log leaves unknown.
            true => format!(
                "the heading error predicted, {shown}, exceeds the limit {limit}°: the calibrated compass and the \
                 attitude disagree by {:.2}° of heading at the attitudes flown; {}{}",
                fit.heading_residual_deg,
                match fit.model {
                    AttitudeModel::SoftIron => {
                        "the attitude's yaw may be this compass's own, the readings may lag it, or iron moved".to_string()
                    }
                    _ => format!(
                        "the {} model leaves soft iron out because the log does not determine it: {more}",
                        fit.model.name()
                    ),
                },
                match fit.samples < FEW_READINGS {
                    true => format!("; log the compass faster ({} readings here)", fit.samples),
                    false => String::new(),
                }
            ),
            false => format!(
                "the heading error predicted, {shown}, exceeds the limit {limit}°: the field's direction in the body \
                 frame reached {:.0} % of the sphere; {more}",
                fit.coverage * 100.0
            ),
        });
    }
    if fit.residual > RESIDUAL_LIMIT {
        reasons.push(format!(
            "the readings are {} of the field from what the attitude says they should be: the attitude and the \
             compass disagree (a yaw steered by this very compass, a lag, iron that moved, or the wrong site)",
            magfit_io::output::pct(fit.residual)
        ));
    }
    let ambiguous =
        fit.candidates.get(1).is_some_and(|c| c.residual < ROTATION_MARGIN * fit.candidates[0].residual);
    if ambiguous && fit.model != AttitudeModel::SoftIron {
        reasons.push(format!(
            "two rotations fit almost alike ({} and {}): the log does not tell the compass's orientation; fly more \
             of the attitudes",
            fit.candidates[0].rotation.name, fit.candidates[1].rotation.name
        ));
    }
    let verdict = if reasons.is_empty() { Verdict::Accept } else { Verdict::Reject };
    if !fit.undetermined.is_empty() && verdict == Verdict::Accept {
        reasons.push(format!(
            "the {} model was fitted: the log's attitudes leave {} parameters of it or of the richer models \
             undetermined; {more}",
            fit.model.name().replace('_', " "),
            fit.undetermined.len()
        ));
    }
    let range =
        current.iter().fold([f64::INFINITY, f64::NEG_INFINITY], |[lo, hi], &c| [lo.min(c), hi.max(c)]);
    let c = &fit.calibration;
    let q = fit.alignment.quaternion();
    let report = AttitudeReport {
        source: source.clone(),
        columns: samples.columns.clone(),
        instance: samples.instance,
        device_id: (!file.is_stdin()).then(|| magfit_io::input::device_id(&samples, &file.source)).flatten(),
        samples: fit.samples,
        offset: [c.offset.x, c.offset.y, c.offset.z],
        matrix: [0, 1, 2].map(|i| [0, 1, 2].map(|j| c.matrix[(i, j)])),
        field: c.field,
        verdict,
        reasons,
        predicted_heading_error_deg: predicted,
        attitude: AttitudeJson {
            model: fit.model.name().into(),
            chosen_by: chosen_by.into(),
            attitude_columns: ATTITUDE_COLUMNS.iter().map(|c| c.to_string()).collect(),
            site_from: site_from.into(),
            rotation: RotationJson { number: fit.rotation.0.number, name: fit.rotation.0.name.into() },
            rotation_off_deg: fit.rotation.1,
            candidates: fit
                .candidates
                .iter()
                .take(3)
                .map(|c| RotationCandidateJson {
                    number: c.rotation.number,
                    name: c.rotation.name.into(),
                    residual_rms: c.residual,
                })
                .collect(),
            alignment: [q.w, q.i, q.j, q.k],
            motor: fit.motor.map(|k| MotorJson {
                column: "current_a".into(),
                per_ampere: [k.x, k.y, k.z],
                range,
            }),
            parameters: fit
                .parameters
                .iter()
                .map(|p| ParameterJson {
                    name: p.name.clone(),
                    value: p.value,
                    standard_error: p.standard_error,
                    determined: p.determined,
                })
                .collect(),
            undetermined: fit.undetermined.clone(),
            residual_rms: fit.residual,
            coverage: fit.coverage,
            spread_deg: fit.spread_deg,
            heading_uncertainty_deg: fit.heading_uncertainty_deg,
            heading_residual_deg: fit.heading_residual_deg,
        },
        wmm,
    };
    Ok((report, gauss))
}
