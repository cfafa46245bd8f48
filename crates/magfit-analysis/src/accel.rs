//! The accelerometer beside the magnetometer (`fit`, `judge`, `apply`): its columns, the
//! samples where the sensor was still, the two sensors' alignment, the dip and the
//! heading error predicted. The mathematics is `magfit::heading`.

use crate::options::{AccelFlags, AccelReads, GyroFlags};
use crate::Error as CliError;
use magfit::heading::{align, still};
use magfit::nalgebra::{Matrix3, Vector3};
use magfit::Calibration;
use magfit_io::input::{self, Column};
use magfit_io::output::{AccelerometerJson, HeadingJson, WmmJson};
use magfit_io::Source;

/// An accelerometer's readings, one per sample (`None`: empty), and a gyroscope's when
/// the file has one.
pub struct Accelerometer {
    pub columns: [String; 3],
    pub readings: Vec<Option<Vector3<f64>>>,
    pub rates: Option<Vec<Option<Vector3<f64>>>>,
    pub reads: AccelReads,
    /// The accelerometer's own calibration, applied to `readings`.
    pub calibration: Option<Calibration>,
    /// The samples a still stretch must last ([`still::min_run`] of the time column).
    pub min_run: usize,
}

/// The axis letter of a column named `stem` + axis (`acc_x`, `AccX`, `Accelerometer X
/// (g)`, `ax`, `linear_acceleration.x`): what follows the stem, after separators, must be
/// the letter and then nothing or no letter.
fn axis_after(name: &str, stems: &[&str]) -> Option<char> {
    let lower = name.trim_matches('"').trim().to_ascii_lowercase();
    stems.iter().find_map(|stem| {
        let rest = lower.strip_prefix(stem)?;
        let rest = if stem.len() > 1 { rest.trim_start_matches(['_', '.', '-', ' ']) } else { rest };
        let mut chars = rest.chars();
        let axis = chars.next().filter(|c| matches!(c, 'x' | 'y' | 'z'))?;
        chars.next().is_none_or(|c| !c.is_ascii_alphabetic()).then_some(axis)
    })
}

/// The header's x, y, z columns named with one of `stems`, each axis once.
pub(crate) fn named_axes(header: &[String], stems: &[&str]) -> Option<[usize; 3]> {
    let pick = |axis: char| {
        let mut found = header.iter().enumerate().filter(|(_, n)| axis_after(n, stems) == Some(axis));
        let first = found.next()?.0;
        found.next().is_none().then_some(first)
    };
    Some([pick('x')?, pick('y')?, pick('z')?])
}

pub(crate) const ACCEL: &[&str] =
    &["linear_acceleration", "accelerometer", "acceleration", "accel", "acc", "a"];
pub(crate) const GYRO: &[&str] = &["angular_velocity", "gyroscope", "gyro", "gyr"];

fn vectors(table: &[Vec<Option<f64>>], scale: f64) -> Vec<Option<Vector3<f64>>> {
    (0..table[0].len())
        .map(|i| Some(Vector3::new(table[0][i]?, table[1][i]?, table[2][i]?) * scale))
        .collect()
}

/// The accelerometer of `samples`' file: `--acc-columns`, else columns named like one;
/// `None` when there is none. The gyroscope (`--gyro`, else named columns) only decides
/// which samples are still.
pub fn accelerometer(
    samples: &input::Samples,
    file: &Source,
    flags: &AccelFlags,
    gyro: Option<&GyroFlags>,
) -> Result<Option<Accelerometer>, CliError> {
    let calibration = flags.acc_calibration.as_deref().map(acc_calibration).transpose()?;
    accelerometer_with(samples, file, flags, gyro, calibration)
}

/// An accelerometer's calibration file (`fit --sensor accel -o FILE`).
pub fn acc_calibration(path: &std::path::Path) -> Result<Calibration, CliError> {
    let name = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| {
        CliError::input(&name, None, format!("cannot read the accelerometer's calibration: {e}"))
    })?;
    let doc: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| CliError::input(&name, Some(e.line()), format!("not a calibration: {e}")))?;
    if doc["sensor"] != "accel" {
        return Err(CliError::input(
            &name,
            None,
            "not an accelerometer's calibration (make one with magfit fit FILE --sensor accel -o FILE)"
                .into(),
        ));
    }
    serde_json::from_value(doc).map_err(|e| CliError::input(&name, None, format!("not a calibration: {e}")))
}

/// [`accelerometer`] with its readings calibrated by `calibration`.
pub fn accelerometer_with(
    samples: &input::Samples,
    file: &Source,
    flags: &AccelFlags,
    gyro: Option<&GyroFlags>,
    calibration: Option<Calibration>,
) -> Result<Option<Accelerometer>, CliError> {
    let header = samples.layout.header.as_deref().unwrap_or(&[]);
    let name_of =
        |i: usize| header.get(i).map_or(format!("column {}", i + 1), |n| n.trim_matches('"').to_string());
    let columns: Vec<Column> = match &flags.acc_columns {
        Some(spec) => {
            input::parse_column_list(spec, 3).map_err(|m| CliError::input("--acc-columns", None, m))?
        }
        None => match named_axes(header, ACCEL) {
            Some(found) if !file.is_stdin() => found.iter().map(|&i| Column::Index(i + 1)).collect(),
            _ => return Ok(None),
        },
    };
    let table = input::read_columns(samples, file, &columns)?;
    let names = columns.iter().map(|c| match c {
        Column::Index(i) => name_of(i - 1),
        Column::Name(n) => n.clone(),
    });
    let names: Vec<String> = names.collect();
    let rates = match gyro.and_then(|g| g.gyro.as_ref()) {
        Some(spec) => {
            Some(input::parse_column_list(spec, 3).map_err(|m| CliError::input("--gyro", None, m))?)
        }
        None if gyro.is_some() => {
            named_axes(header, GYRO).map(|g| g.iter().map(|&i| Column::Index(i + 1)).collect())
        }
        None => None,
    };
    let rates = match rates {
        Some(columns) => {
            let degrees = gyro.is_some_and(|g| g.gyro_units == "deg/s")
                || columns.iter().any(
                    |c| matches!(c, Column::Index(i) if name_of(i - 1).to_ascii_lowercase().contains("deg")),
                );
            let scale = if degrees { std::f64::consts::PI / 180.0 } else { 1.0 };
            Some(vectors(&input::read_columns(samples, file, &columns)?, scale))
        }
        None => None,
    };
    // A time column gives the still stretch's length in samples; without one (or with one
    // that does not increase), a few samples.
    let min_run = crate::reading::timed_columns(samples, file, "time", Vec::new())
        .map_or(still::RUN_WITHOUT_TIMES, |(times, _)| still::min_run(&times));
    Ok(Some(Accelerometer {
        columns: [names[0].clone(), names[1].clone(), names[2].clone()],
        readings: vectors(&table, 1.0)
            .into_iter()
            .map(|a| a.map(|a| calibration.map_or(a, |c| c.apply(&a))))
            .collect(),
        rates,
        reads: flags.accel_reads.unwrap_or(AccelReads::Up),
        calibration,
        min_run,
    }))
}

/// The judgement's words for an accelerometer (`--sensor accel`): its "field" is
/// gravity's reaction, which points up.
pub fn for_accelerometer(text: &str) -> String {
    text.replace(
        "points along the Earth's field (north and down in the northern hemisphere, north and up in the southern)",
        "points up",
    )
    .replace("points along the Earth's field", "points up")
    .replace("with the field along", "with gravity along")
}

/// [`for_accelerometer`] over a judgement's reasons and missing directions.
pub fn judgement_for_accelerometer(
    reasons: &mut [String],
    missing: &mut [magfit::judge::coverage::MissingDirection],
) {
    for r in reasons.iter_mut() {
        *r = for_accelerometer(r);
    }
    for m in missing.iter_mut() {
        m.advice = for_accelerometer(&m.advice);
    }
}

/// No gyroscope (`--sensor accel` calibrates without one).
pub fn no_gyro() -> GyroFlags {
    GyroFlags { gyro: None, gyro_units: "rad/s".into() }
}

/// Fewest still poses an accelerometer is calibrated from (`--sensor accel`).
pub const MIN_POSES: usize = 6;

/// `--sensor accel`: the accelerometer's still samples take the readings' place (a
/// sphere of radius g, as the magnetometer's is of radius F), and the field they should
/// have: 9.80665 when they are in m/s², 1 when in g (`None`: another unit, counts).
pub fn as_accelerometer(
    samples: &mut input::Samples,
    file: &Source,
    flags: &AccelFlags,
    gyro: &GyroFlags,
) -> Result<Option<f64>, CliError> {
    if flags.acc_calibration.is_some() {
        return Err(CliError::input(
            "--acc-calibration",
            None,
            "--sensor accel calibrates the accelerometer from its raw readings: leave out --acc-calibration"
                .into(),
        ));
    }
    let acc = accelerometer(samples, file, flags, Some(gyro))?.ok_or_else(|| {
        CliError::input(
            &samples.source,
            None,
            "--sensor accel: no accelerometer columns (named ax, acc_x, accel_x, …): say --acc-columns A,B,C"
                .into(),
        )
    })?;
    let readings: Vec<Vector3<f64>> =
        acc.readings.iter().map(|a| a.unwrap_or(Vector3::repeat(f64::NAN))).collect();
    let rates: Option<Vec<Vector3<f64>>> =
        acc.rates.as_ref().map(|r| r.iter().map(|w| w.unwrap_or(Vector3::repeat(f64::INFINITY))).collect());
    // Stillness here must not trust the unit's scale (|a| within 10 % of the median), and
    // must see through slow motion: every axis steady over the stretch (a static-interval
    // detector in the manner of Tedaldi et al. 2014), its standard deviation under three
    // times the sensor's own noise (the quietest tenth of the stretches), and at least
    // 0.5 % of g.
    let options = still::StillOptions { min_run: acc.min_run, tolerance: 0.1, ..Default::default() };
    let mut calm = still::still(&readings, rates.as_deref(), &options);
    let g = still::gravity(&readings).unwrap_or(f64::NAN);
    let half = acc.min_run.max(2) / 2;
    let spread: Vec<f64> = (0..readings.len())
        .map(|i| {
            let window = &readings[i.saturating_sub(half)..(i + half + 1).min(readings.len())];
            let n = window.len() as f64;
            let mean: Vector3<f64> = window.iter().sum::<Vector3<f64>>() / n;
            let var = window.iter().map(|a| (a - mean).map(|d| d * d)).sum::<Vector3<f64>>() / n;
            var.max().sqrt()
        })
        .collect();
    let mut sorted: Vec<f64> = spread.iter().copied().filter(|s| s.is_finite()).collect();
    sorted.sort_by(f64::total_cmp);
    let quiet = sorted.get(sorted.len() / 10).copied().unwrap_or(f64::NAN);
    let limit = (3.0 * quiet).max(0.005 * g);
    let steady: Vec<bool> = spread.iter().map(|s| *s <= limit).collect();
    for (c, s) in calm.iter_mut().zip(&steady) {
        *c &= *s;
    }
    let poses = calm.windows(2).filter(|w| w[1] && !w[0]).count() + usize::from(calm.first() == Some(&true));
    let points: Vec<Vector3<f64>> = readings.iter().zip(&calm).filter(|(_, &c)| c).map(|(a, _)| *a).collect();
    if poses < MIN_POSES {
        return Err(CliError::input(
            &samples.source,
            None,
            format!(
                "--sensor accel: {poses} still poses (of at least 0.25 s) in {}; an accelerometer's calibration                  needs at least {MIN_POSES}, each face of the sensor up in turn",
                acc.columns.join(", ")
            ),
        ));
    }
    let g = still::gravity(&points).unwrap_or(g);
    samples.column_note =
        format!("the accelerometer's {} still samples in {poses} poses, --sensor accel", points.len());
    samples.points = points;
    samples.columns = acc.columns;
    // The rows are no longer the file's: nothing may map samples back to lines or times.
    samples.layout.time = None;
    samples.units = None;
    Ok(if (g - 9.80665).abs() < 0.5 {
        Some(9.80665)
    } else if (g - 1.0).abs() < 0.05 {
        Some(1.0)
    } else {
        None
    })
}

/// The still samples, the alignment of the calibrated `raw` readings with the
/// accelerometer, the dip and the heading error predicted from the calibration's ε
/// (`predicted`, a share) at the site's inclination (else the dip measured).
pub fn analyse(
    raw: &[Vector3<f64>],
    acc: &Accelerometer,
    calibration: &Calibration,
    inclination: Option<f64>,
    predicted: Option<f64>,
) -> HeadingJson {
    let readings: Vec<Vector3<f64>> =
        acc.readings.iter().map(|a| a.unwrap_or(Vector3::repeat(f64::NAN))).collect();
    let rates: Option<Vec<Vector3<f64>>> =
        acc.rates.as_ref().map(|r| r.iter().map(|w| w.unwrap_or(Vector3::repeat(f64::INFINITY))).collect());
    let gravity = still::gravity(&readings).unwrap_or(f64::NAN);
    let options = still::StillOptions { min_run: acc.min_run, ..Default::default() };
    let calm = still::still(&readings, rates.as_deref(), &options);
    let (_, d, m) =
        magfit::heading::still_pairs(raw, &readings, &calm, calibration, acc.reads == AccelReads::Down);
    let alignment = align::align(&d, &m, inclination).ok();
    let dip = alignment.as_ref().map(|a| a.dip_deg);
    // The alignment's part only when `apply` turns the heading by it.
    let applied =
        alignment.as_ref().filter(|a| a.uncertainty_deg <= APPLY_LIMIT_DEG).map(|a| a.covariance_matrix());
    let (predicted_heading_error_deg, predicted_heading_error_tilted_deg) =
        match (predicted, inclination.or(dip)) {
            (Some(e), Some(i)) => (
                Some(magfit::heading::predicted_error_deg(e, i, applied.as_ref())),
                Some(magfit::heading::predicted_error_tilted_deg(e, i, applied.as_ref())),
            ),
            _ => (None, None),
        };
    HeadingJson {
        accelerometer: AccelerometerJson {
            columns: acc.columns.clone(),
            reads: if acc.reads == AccelReads::Up { "up" } else { "down" }.into(),
            gravity,
            still: d.len(),
            calibration: acc.calibration,
        },
        dip_uncertainty_deg: alignment.as_ref().map(|a| a.dip_uncertainty_deg),
        dip_deg: dip,
        alignment,
        predicted_heading_error_deg,
        predicted_heading_error_tilted_deg,
    }
}

/// The text lines of [`analyse`]'s result, the dip set against the site's model.
pub fn lines(h: &HeadingJson, wmm: Option<&WmmJson>, samples: usize) -> String {
    let a = &h.accelerometer;
    let mut out = format!(
        "accel     {}: {} of {samples} samples still (|a| within 2 % of {} for 0.25 s{}) and in the fitted field\n",
        a.columns.join(", "),
        h.accelerometer.still,
        magfit_io::output::sig(a.gravity),
        match (a.reads == "down", a.calibration.is_some()) {
            (true, true) => ", read as gravity, calibrated",
            (true, false) => ", read as gravity",
            (false, true) => ", calibrated",
            (false, false) => "",
        }
    );
    let heading = |out: &mut String, what: &str| {
        if let Some(e) = h.predicted_heading_error_deg {
            let tilted = h.predicted_heading_error_tilted_deg.map_or(String::new(), |t| {
                format!(", {t:.2}° with roll and pitch to ±{:.0}°", magfit::heading::TILT_DEG)
            });
            *out += &format!(
                "heading   {e:.2}° RMS predicted over level attitudes and every heading{tilted} ({what})\n"
            );
        }
    };
    let Some(al) = &h.alignment else {
        out += &format!(
            "alignment not determined: {} still samples do not fix the magnetometer's rotation against the \
             accelerometer (hold the sensor still for a moment in several orientations, tilted as well as turned)\n",
            a.still
        );
        heading(&mut out, "the calibration's part; the axes taken as the accelerometer's");
        return out;
    };
    let axes = match al.axes.as_deref() {
        Some("+x,+y,+z") | None => String::new(),
        Some(axes) => {
            format!(" after the axes {axes} (the magnetometer's axes that are the accelerometer's x, y, z)")
        }
    };
    let applied = al.uncertainty_deg <= APPLY_LIMIT_DEG;
    out += &format!(
        "alignment {:.2}° ± {:.2}° (95 %){axes}: the magnetometer's rotation against the accelerometer{}\n",
        al.angle_deg,
        al.uncertainty_deg,
        match (applied, al.axes.as_deref()) {
            (true, _) => "",
            (false, Some(_)) => "; known too loosely to apply beyond the axes (more than 3°)",
            (false, None) => "; known too loosely to apply (more than 3°)",
        }
    );
    if al.mirrored() {
        out += "          the magnetometer's axes are a mirror image of the accelerometer's; if the accelerometer \
                reports gravity rather than specific force, say --accel-reads down\n";
    }
    out += &format!("dip       {:.2}° ± {:.2}° measured", al.dip_deg, al.dip_uncertainty_deg);
    if let Some(w) = wmm {
        let (i, u) = (w.field.inclination_deg, w.field.inclination_uncertainty_deg);
        let off = al.dip_deg - i;
        let allowed = 2.0 * (u * u + al.dip_uncertainty_deg * al.dip_uncertainty_deg).sqrt();
        out += &format!(
            "; the model's {i:.2}° ± {u:.2}°: {}",
            if off.abs() <= allowed {
                "agrees".to_string()
            } else {
                format!(
                    "{off:+.2}° off, more than both uncertainties allow (the field here is not the model's)"
                )
            }
        );
    }
    out.push('\n');
    heading(
        &mut out,
        if applied {
            "calibration and alignment"
        } else {
            "the calibration's part; the axes taken as the accelerometer's"
        },
    );
    out
}

/// `--max-heading-error`: the reason to reject, when the prediction is over the limit or
/// there is none.
pub fn over_limit(limit: Option<f64>, h: Option<&HeadingJson>) -> Result<Option<String>, CliError> {
    let Some(limit) = limit else { return Ok(None) };
    if !(limit.is_finite() && limit > 0.0) {
        return Err(CliError::input(
            "--max-heading-error",
            None,
            "must be a positive number of degrees".into(),
        ));
    }
    Ok(match h.and_then(|h| h.predicted_heading_error_deg) {
        Some(e) if e <= limit => None,
        Some(e) => Some(format!("the predicted heading error {e:.2}° is over --max-heading-error {limit}°")),
        None => Some(format!(
            "no heading error can be predicted to hold to --max-heading-error {limit}°: that needs an \
             accelerometer's still samples in several orientations"
        )),
    })
}

/// The heading axis `--forward` names.
pub fn forward(spec: &str) -> Result<Vector3<f64>, CliError> {
    let (sign, axis) = match spec.trim().strip_prefix('-') {
        Some(rest) => (-1.0, rest),
        None => (1.0, spec.trim().trim_start_matches('+')),
    };
    let unit = match axis.to_ascii_lowercase().as_str() {
        "x" => Vector3::x(),
        "y" => Vector3::y(),
        "z" => Vector3::z(),
        _ => {
            return Err(CliError::input(
                "--forward",
                None,
                format!("expected x, y, z, -x, -y or -z, got {spec:?}"),
            ))
        }
    };
    Ok(unit * sign)
}

pub use magfit_io::output::ALIGNMENT_LIMIT_DEG as APPLY_LIMIT_DEG;

/// The alignment a calibration document holds, as `apply` turns the heading by it
/// ([`align::Alignment::applied`]; `None`: it has none, or none known well enough).
pub fn alignment_of(doc: &serde_json::Value) -> Option<Matrix3<f64>> {
    let a: align::Alignment = serde_json::from_value(doc.get("alignment")?.clone()).ok()?;
    let r = a.applied(APPLY_LIMIT_DEG)?;
    // A hand-edited matrix must still be orthogonal.
    ((r.transpose() * r - Matrix3::identity()).norm() < 1e-6).then_some(r)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn accelerometer_columns_are_found_by_their_names() {
        let h = |names: &[&str]| names.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        assert_eq!(named_axes(&h(&["ax", "ay", "az", "mx", "my", "mz"]), ACCEL), Some([0, 1, 2]));
        assert_eq!(
            named_axes(&h(&["t_s", "mag_x_uT", "mag_y_uT", "mag_z_uT", "acc_x", "acc_y", "acc_z"]), ACCEL),
            Some([4, 5, 6])
        );
        assert_eq!(named_axes(&h(&["AccX", "AccY", "AccZ"]), ACCEL), Some([0, 1, 2]));
        assert_eq!(
            named_axes(&h(&["Accelerometer X (g)", "Accelerometer Y (g)", "Accelerometer Z (g)"]), ACCEL),
            Some([0, 1, 2])
        );
        assert_eq!(
            named_axes(
                &h(&["linear_acceleration.x", "linear_acceleration.y", "linear_acceleration.z"]),
                ACCEL
            ),
            Some([0, 1, 2])
        );
        // Not an accelerometer: "axis", and two columns for one axis.
        assert_eq!(named_axes(&h(&["axis", "ay", "az"]), ACCEL), None);
        assert_eq!(named_axes(&h(&["ax", "acc_x", "ay", "az"]), ACCEL), None);
        assert_eq!(named_axes(&h(&["gyr_x", "gyr_y", "gyr_z"]), GYRO), Some([0, 1, 2]));
    }
}
