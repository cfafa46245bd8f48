//! `magfit fit FILE --orientation W,X,Y,Z`: the calibration from a reference orientation
//! (core: `magfit::fit::oriented`), beside the blind fit of the same file.

use crate::options::Options;
use crate::reading::Input;
use crate::Error as CliError;
use magfit::fit::oriented::{fit_recording, OrientedOptions, Recording};
use magfit::nalgebra::{UnitQuaternion, Vector3};
use magfit_io::input;
use magfit_io::output::{BlindJson, OrientedReport};

/// The columns of `spec` (`what` names the flag in errors).
fn columns(spec: &str, count: usize, what: &str) -> Result<Vec<input::Column>, CliError> {
    input::parse_column_list(spec, count).map_err(|m| CliError::input(what, None, m))
}

/// The calibration from the reference orientation of `file`, and the blind fit beside it.
pub fn run(args: &Options, file: &Input) -> Result<OrientedReport, CliError> {
    let reference = &args.reference;
    let spec = reference.orientation.as_deref().unwrap_or_default();
    let samples = crate::reading::read_input(file)?;
    let source = samples.source.clone();
    let mut wanted = columns(spec, 4, "--orientation")?;
    if let Some(p) = &reference.position {
        wanted.extend(columns(p, 3, "--position")?);
    }
    if let Some(c) = &reference.rows_where {
        wanted.extend(columns(c, 1, "--rows-where")?);
    }
    let (times, table) = crate::reading::timed_columns(&samples, &file.source, "--orientation", wanted)?;
    let rotations: Vec<Option<UnitQuaternion<f64>>> = (0..times.len())
        .map(|i| crate::reading::rotation(table[0][i], table[1][i], table[2][i], table[3][i]))
        .collect();
    if rotations.iter().all(Option::is_none) {
        return Err(CliError::input(&source, None, format!("no row has a unit quaternion in {spec}")));
    }
    let positions: Option<Vec<Option<Vector3<f64>>>> = reference.position.as_ref().map(|_| {
        (0..times.len()).map(|i| Some(Vector3::new(table[4][i]?, table[5][i]?, table[6][i]?))).collect()
    });
    let flag = reference.rows_where.as_ref().map(|_| &table[table.len() - 1]);
    let keep = |i: usize| flag.is_none_or(|f| f[i].is_some_and(|v| v != 0.0));
    if let Some(lag) = reference.lag {
        if !(lag.is_finite() && lag.abs() < 1000.0) {
            return Err(CliError::input("--lag", None, format!("milliseconds within ±1000, got {lag}")));
        }
    }
    let recording = Recording {
        times: &times,
        readings: &samples.points,
        rotations: &rotations,
        positions: positions.as_deref(),
        keep: &keep,
    };
    let options = OrientedOptions { gradient: positions.is_some(), ..OrientedOptions::default() };
    let oriented = fit_recording(&recording, reference.lag.map(|ms| ms / 1e3), &options)
        .map_err(|e| crate::reading::fit_error(&samples, e))?;
    let fit = &oriented.fit;
    // How stable this truth is: each half in time of the rows fitted, against the whole.
    let truth = magfit::Distortion::undone_by(&fit.calibration);
    let middle = oriented.rows[oriented.rows.len() / 2];
    let half = |first: bool| {
        let keep = |i: usize| keep(i) && ((i < middle) == first);
        let part = Recording { keep: &keep, ..recording };
        fit_recording(&part, Some(oriented.lag), &options)
            .map_or(f64::INFINITY, |h| magfit::vector_error(&h.fit.calibration, &truth))
    };
    let halves = [half(true), half(false)];
    // The blind fit of the whole file as recorded, as `magfit fit` makes it.
    let blind = magfit::calibrate(samples.points.clone(), &args.judge.pipeline(args.known, None));
    let blind = blind.fit().ok().map(|f| BlindJson {
        vector_error: magfit::vector_error(&f.calibration, &truth),
        predicted_error: blind.judgement.predicted_error,
        verdict: blind.judgement.verdict,
    });
    let c = &fit.calibration;
    let q = fit.alignment.quaternion();
    let report = OrientedReport {
        source: source.clone(),
        columns: samples.columns.clone(),
        orientation_columns: spec.split(',').map(|s| s.trim().to_string()).collect(),
        rows: samples.points.len(),
        samples: fit.samples,
        lag_s: oriented.lag,
        lag_found: oriented.lag_found,
        offset: [c.offset.x, c.offset.y, c.offset.z],
        matrix: std::array::from_fn(|r| std::array::from_fn(|k| c.matrix[(r, k)])),
        field: c.field,
        alignment: [q.w, q.i, q.j, q.k],
        alignment_deg: fit.alignment.angle().to_degrees(),
        field_world: [fit.field_world.x, fit.field_world.y, fit.field_world.z],
        gradient: fit.gradient.map(|g| std::array::from_fn(|r| std::array::from_fn(|k| g[(r, k)]))),
        residual_rms_units: fit.residual_rms,
        halves,
        blind,
    };
    Ok(report)
}
