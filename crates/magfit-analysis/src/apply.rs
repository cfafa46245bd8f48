//! `apply`: a calibration document applied to a recording — the calibrated readings, and
//! with an accelerometer (or a level-turn or attitude-aided calibration) the heading.

use crate::options::{AccelFlags, SiteFlags};
use crate::reading::{Input, Notice};
use crate::Error as CliError;
use magfit::nalgebra::{Matrix3, Vector3};
use magfit::Calibration;
use magfit_io::input::{self, Column};
use std::io::Write;

/// What `apply` is asked besides the recording.
#[derive(Debug, Clone)]
pub struct ApplyOptions {
    /// The calibration document's name (in messages) and text.
    pub calibration: (String, String),
    pub accel: AccelFlags,
    pub site: SiteFlags,
    /// The heading axis, `x`, `-y`, ….
    pub forward: String,
    /// The compass's mounting (`--mount`), else the calibration's: the heading is of its x.
    pub mount: Option<String>,
}

/// A calibration applied to a recording: its rows, ready to be written.
pub struct Applied {
    bytes: Vec<u8>,
    samples: input::Samples,
    cal: Calibration,
    others: Vec<usize>,
    current: Option<(Vector3<f64>, Vec<Option<f64>>, f64)>,
    acc: Option<crate::accel::Accelerometer>,
    fixed_down: Option<Vector3<f64>>,
    attitude_downs: Option<Vec<Option<Vector3<f64>>>>,
    gravity: bool,
    alignment: Matrix3<f64>,
    forward: Vector3<f64>,
    deviation: Option<magfit::heading::deviation::Deviation>,
    declination: Option<f64>,
}

/// A calibrated field this far from the calibration's (as a factor) means other units.
const UNITS_FACTOR: f64 = 2.0;

/// Apply the calibration of `args` to `file`; warnings go to `file`'s notices.
pub fn apply(file: &Input, args: &ApplyOptions) -> Result<Applied, CliError> {
    let (name, text) = (&args.calibration.0, &args.calibration.1);
    let warn = |text: String| (file.notify)(&Notice::Warning(text));
    let cal: Calibration = serde_json::from_str(text)
        .map_err(|e| CliError::input(name, Some(e.line()), format!("not a calibration: {e}")))?;
    let doc: serde_json::Value = serde_json::from_str(text).unwrap_or_default();
    // The columns the calibration was fitted on, unless told otherwise.
    let recorded = recorded_columns(&doc);
    let given = crate::reading::columns(&file.flags)?;
    let columns = given.clone().or_else(|| recorded.clone().map(|(c, _)| c));
    let source = file.source.name();
    let bytes = file.source.text()?;
    let samples = input::parse_with(&bytes[..], source.clone(), columns.as_ref(), file.flags.skip_bad_lines)
        .map_err(|e| match (&given, &recorded) {
            (None, Some((_, names))) => e.with_hint(&format!(
                "{name} was fitted on columns {names}: set --columns to apply it to others"
            )),
            _ => e,
        })?;
    // Of several magnetometers, the one `--instance` names, else the one the calibration
    // was fitted on.
    let instance = file.flags.instance.or_else(|| doc["instance"].as_u64().map(|n| n as usize));
    let samples =
        crate::reading::one_of_several(&bytes, samples, &file.source, instance, file.flags.skip_bad_lines)?;
    if doc["verdict"] == "reject" {
        let why = doc["reasons"][0].as_str().unwrap_or("see its reasons");
        warn(format!("{name}: its data were judged REJECT ({why}); calibrated values may be off"));
    }
    let mut magnitudes: Vec<f64> = samples
        .points
        .iter()
        .step_by(samples.points.len().div_ceil(10_000))
        .map(|p| cal.apply(p).norm())
        .collect();
    magnitudes.sort_by(f64::total_cmp);
    let typical = magnitudes[magnitudes.len() / 2];
    if !(typical / cal.field < UNITS_FACTOR && cal.field / typical < UNITS_FACTOR) {
        warn(format!(
            "{source}: calibrated magnitudes are about {} against the calibration's field {}: \
             are the input's units those it was fitted in?",
            magfit_io::output::sig(typical),
            magfit_io::output::sig(cal.field)
        ));
    }
    // With an accelerometer: the tilt-compensated heading of --forward, and the true
    // heading with the site's declination.
    // (An accelerometer's own calibration has no heading.)
    let acc = match doc["sensor"].as_str() {
        Some("accel") => None,
        _ => {
            // The accelerometer's calibration the alignment was found with, unless another is given.
            let calibration = match &args.accel.acc_calibration {
                Some(path) => Some(crate::accel::acc_calibration(path)?),
                None => serde_json::from_value(doc["accelerometer"]["calibration"].clone()).ok(),
            };
            crate::accel::accelerometer_with(&samples, &file.source, &args.accel, None, calibration)?
        }
    };
    let mount = match args.mount.as_deref() {
        Some(m) => Some(m.to_string()),
        None => doc["planar"]["mount"]["name"].as_str().map(str::to_string),
    };
    let forward = match crate::options::mount(mount.as_deref())? {
        Some(m) if args.forward.trim() != "x" => {
            return Err(CliError::input(
                "--forward",
                None,
                format!("the mounting ({}) says which axis is forward: leave out --forward", m.name),
            ))
        }
        Some(m) => m.matrix().transpose() * Vector3::x(),
        None => crate::accel::forward(&args.forward)?,
    };
    if doc.get("deviation").is_some() && args.forward.trim() != "x" {
        return Err(CliError::input(
            "--forward",
            None,
            format!("{name}'s deviation curve is that of the heading of +x: leave out --forward"),
        ));
    }
    let declination = crate::site::site(&args.site)?.map(|w| w.field.declination_deg);
    let gravity = match (args.accel.accel_reads, doc["accelerometer"]["reads"].as_str()) {
        (Some(r), _) => r == crate::options::AccelReads::Down,
        (None, reads) => reads == Some("down"),
    };
    let alignment = crate::accel::alignment_of(&doc)
        .or_else(|| planar_alignment(&doc))
        .or_else(|| attitude_alignment(&doc));
    // An attitude-aided calibration: its motor term against the file's current, and the
    // vehicle's attitude for the heading's down.
    let motor = serde_json::from_value::<[f64; 3]>(doc["attitude"]["motor"]["per_ampere"].clone())
        .ok()
        .zip(doc["attitude"]["motor"]["column"].as_str().map(str::to_string));
    let layout = &samples.layout;
    let has = |name: &str| {
        layout
            .header
            .as_ref()
            .is_some_and(|h| h.iter().any(|n| n.trim_matches('"').eq_ignore_ascii_case(name)))
    };
    let current: Option<(magfit::nalgebra::Vector3<f64>, Vec<Option<f64>>, f64)> = match &motor {
        Some((k, column)) if has(column) => {
            let c = input::read_columns(&samples, &file.source, &[Column::Name(column.clone())])?.remove(0);
            let known: Vec<f64> = c.iter().flatten().copied().collect();
            let mean = known.iter().sum::<f64>() / known.len().max(1) as f64;
            Some(((*k).into(), c, mean))
        }
        Some((_, column)) => {
            warn(format!(
                "{name}: its motor term needs the current ({column}), which {source} does not \
                 have: applied without it"
            ));
            None
        }
        None => None,
    };
    let attitude_downs: Option<Vec<Option<magfit::nalgebra::Vector3<f64>>>> =
        match (doc.get("attitude").is_some(), &acc) {
            (true, None) if crate::attitude::ATTITUDE_COLUMNS.iter().all(|c| has(c)) => {
                let names = crate::attitude::ATTITUDE_COLUMNS.map(|c| Column::Name(c.to_string()));
                let q = input::read_columns(&samples, &file.source, &names)?;
                Some(
                    (0..samples.points.len())
                        .map(|k| {
                            crate::reading::rotation(q[0][k], q[1][k], q[2][k], q[3][k])
                                .map(|r| r.inverse() * magfit::nalgebra::Vector3::z())
                        })
                        .collect(),
                )
            }
            _ => None,
        };
    // A deviation curve against a known heading corrects the compass's heading.
    let deviation = serde_json::from_value::<[f64; 5]>(doc["deviation"]["coefficients_deg"].clone())
        .ok()
        .map(|coefficients| magfit::heading::deviation::Deviation {
            coefficients,
            residual_rms_deg: 0.0,
            before_rms_deg: 0.0,
            pairs: 0,
        });
    // A level-turn calibration without an accelerometer: its turning axis is down.
    let fixed_down: Option<magfit::nalgebra::Vector3<f64>> = match acc {
        None => serde_json::from_value::<[f64; 3]>(doc["planar"]["down"].clone()).ok().map(Into::into),
        Some(_) => None,
    };
    if acc.is_some() && alignment.is_none() {
        warn(format!(
            "{name}: no alignment known to {}° (95 %): the heading takes the magnetometer's axes as \
             the accelerometer's",
            crate::accel::APPLY_LIMIT_DEG
        ));
    }
    let alignment = alignment.unwrap_or_else(magfit::nalgebra::Matrix3::identity);
    // The other columns (time, say) are kept, before the calibrated ones.
    let others: Vec<usize> = (0..layout.fields).filter(|i| !layout.columns.contains(i)).collect();
    Ok(Applied {
        bytes,
        samples,
        cal,
        others,
        current,
        acc,
        fixed_down,
        attitude_downs,
        gravity,
        alignment,
        forward,
        deviation,
        declination,
    })
}

impl Applied {
    /// The other columns as read, then x, y, z, magnitude (and the heading), one row per
    /// sample under a header.
    pub fn write(&self, out: &mut dyn Write) -> std::io::Result<()> {
        let Applied {
            bytes,
            samples,
            cal,
            others,
            current,
            acc,
            fixed_down,
            attitude_downs,
            gravity,
            alignment,
            forward,
            deviation,
            declination,
        } = self;
        let (fixed_down, gravity, alignment, declination) = (*fixed_down, *gravity, *alignment, *declination);
        let forward = *forward;
        let layout = &samples.layout;
        let mut head: Vec<String> = others
            .iter()
            .map(|&i| match &layout.header {
                Some(h) if h.len() > i && !h[i].is_empty() => h[i].clone(),
                _ => format!("column {}", i + 1),
            })
            .collect();
        head.extend(["x", "y", "z", "magnitude"].map(String::from));
        if acc.is_some() || fixed_down.is_some() || attitude_downs.is_some() {
            head.push("heading_deg".into());
            if declination.is_some() {
                head.push("true_heading_deg".into());
            }
        }
        writeln!(out, "{}", head.join(","))?;
        let rows = input::data_rows(bytes, samples);
        for (k, (p, row)) in samples.points.iter().zip(rows).enumerate() {
            // A row without a current takes the file's mean.
            let c = match &current {
                Some((motor, amps, mean)) => cal.apply(&(p - motor * amps[k].unwrap_or(*mean))),
                None => cal.apply(p),
            };
            if !others.is_empty() {
                let fields = layout.split(&row);
                for &i in others {
                    write!(out, "{},", fields.get(i).copied().unwrap_or(""))?;
                }
            }
            write!(out, "{},{},{},{}", c.x, c.y, c.z, c.norm())?;
            let down = match (&acc, fixed_down, &attitude_downs) {
                (Some(acc), _, _) => Some(acc.readings[k].map(|a| a * if gravity { 1.0 } else { -1.0 })),
                (None, Some(d), _) => Some(Some(d)),
                (None, None, Some(downs)) => Some(downs[k]),
                (None, None, None) => None,
            };
            if let Some(down) = down {
                let h = down
                    .and_then(|d| magfit::heading::heading(&d, &(alignment * c), &forward))
                    .map(|h| deviation.as_ref().map_or(h, |curve| curve.corrected(h)));
                let text = |h: Option<f64>| h.map_or(String::new(), |h| format!("{h:.2}"));
                write!(out, ",{}", text(h))?;
                if let Some(d) = declination {
                    write!(out, ",{}", text(h.map(|h| (h + d).rem_euclid(360.0))))?;
                }
            }
            writeln!(out)?;
        }
        Ok(())
    }
}

/// The rotation an attitude-aided calibration found from the magnetometer's calibrated axes
/// to the vehicle's body (`attitude.alignment`, a quaternion w, x, y, z).
fn attitude_alignment(doc: &serde_json::Value) -> Option<magfit::nalgebra::Matrix3<f64>> {
    let [w, x, y, z]: [f64; 4] = serde_json::from_value(doc["attitude"]["alignment"].clone()).ok()?;
    let q = magfit::nalgebra::UnitQuaternion::from_quaternion(magfit::nalgebra::Quaternion::new(w, x, y, z));
    Some(q.to_rotation_matrix().into_inner())
}

/// The rotation a level-turn calibration found between the magnetometer and the
/// accelerometer: part of that calibration (its tilt is what the turning axis shows
/// against gravity), so always applied.
fn planar_alignment(doc: &serde_json::Value) -> Option<magfit::nalgebra::Matrix3<f64>> {
    let rows: [[f64; 3]; 3] = serde_json::from_value(doc["planar"]["alignment"]["matrix"].clone()).ok()?;
    let r = magfit::nalgebra::Matrix3::from_fn(|i, j| rows[i][j]);
    ((r.transpose() * r - magfit::nalgebra::Matrix3::identity()).norm() < 1e-6 && r.determinant() > 0.0)
        .then_some(r)
}

/// `columns` of a `magfit fit` JSON, as a column choice and as text.
fn recorded_columns(doc: &serde_json::Value) -> Option<([Column; 3], String)> {
    let names: Vec<&str> = doc["columns"].as_array()?.iter().filter_map(|c| c.as_str()).collect();
    let [a, b, c] = names[..] else { return None };
    let column = |n: &str| match n.strip_prefix("column ").and_then(|i| i.parse::<usize>().ok()) {
        Some(i) if i > 0 => Column::Index(i),
        _ => Column::Name(n.to_string()),
    };
    Some(([column(a), column(b), column(c)], names.join(", ")))
}
