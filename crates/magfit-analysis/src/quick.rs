//! `magfit quick FILE --yaw DEG --lat --lon`: the fixed-yaw quick calibration (core:
//! `magfit::fit::quick`) of a still vehicle at a known yaw.

use crate::options::{AccelFlags, SiteFlags, Units};
use crate::reading::Input;
use crate::Error as CliError;
use magfit::fit::quick::{fit_quick, QuickOptions};
use serde::Serialize;
use std::fmt::Write;

/// The quick calibration's document (`apply` reads its `offset`, `matrix`, `field`).
#[derive(Serialize, Debug, Clone)]
pub struct QuickReport {
    pub source: String,
    pub columns: [String; 3],
    pub accelerometer: magfit_io::output::AccelerometerJson,
    pub samples: usize,
    pub offset: [f64; 3],
    pub matrix: [[f64; 3]; 3],
    pub field: f64,
    /// The offset's standard error per axis, input units.
    pub offset_sd: [f64; 3],
    /// The field the sensor should have read, input units.
    pub expected: [f64; 3],
    pub yaw_true_deg: f64,
    pub yaw_magnetic_deg: f64,
    pub roll_deg: f64,
    pub pitch_deg: f64,
    /// RMS of the readings about their mean, a share of the field.
    pub spread: f64,
    pub assumed: Vec<String>,
    pub wmm: magfit_io::output::WmmJson,
}

/// What the quick calibration is asked besides the recording.
#[derive(Debug, Clone)]
pub struct QuickArgs {
    /// The true heading of +x, degrees clockwise from true north.
    pub yaw: f64,
    /// How well it is known, degrees (1σ).
    pub yaw_sd: f64,
    pub units: Option<Units>,
    pub site: SiteFlags,
    pub accel: AccelFlags,
}

/// The quick calibration's document and its text.
#[derive(Debug, Clone)]
pub struct Quick {
    pub report: QuickReport,
    pub text: String,
}

impl Quick {
    /// The document `apply` reads.
    pub fn json(&self) -> String {
        serde_json::to_string_pretty(&self.report).expect("plain data serialises") + "\n"
    }
}

/// The fixed-yaw quick calibration of `input`.
pub fn quick(input: &Input, args: &QuickArgs) -> Result<Quick, CliError> {
    let bad = |flag: &str, m: String| CliError::input(flag, None, m);
    if !(args.yaw.is_finite() && args.yaw_sd.is_finite() && args.yaw_sd >= 0.0) {
        return Err(bad("--yaw", "the yaw and --yaw-sd must be numbers of degrees".into()));
    }
    let mut wmm = crate::site::site(&args.site)?
        .ok_or_else(|| bad("--lat", "a quick calibration needs the site's field: --lat and --lon".into()))?;
    let samples = crate::reading::read_input(input)?;
    let units = crate::units::units_of(args.units, &samples).0;
    let gauss = units.and_then(|u| u.gauss()).ok_or_else(|| {
        bad("--units", "the site's field is in nT: say the input's units (uT, nT, T, gauss or mG)".into())
    })?;
    let acc = crate::accel::accelerometer(&samples, &input.source, &args.accel, None)?.ok_or_else(|| {
        CliError::input(
            &samples.source,
            None,
            "no accelerometer columns (ax…, acc_x…, or --acc-columns): the tilt is needed".into(),
        )
    })?;
    let sign = if acc.reads == crate::options::AccelReads::Down { 1.0 } else { -1.0 };
    let (readings, downs): (Vec<_>, Vec<_>) = samples
        .points
        .iter()
        .zip(&acc.readings)
        .filter_map(|(m, a)| Some((*m, (a.as_ref()? * sign).try_normalize(1e-12)?)))
        .unzip();
    let field = wmm.field.field_nt * 1e-5 / gauss;
    let declination = wmm.field.declination_deg;
    let magnetic = args.yaw - declination;
    let options = QuickOptions {
        yaw_deg: magnetic,
        yaw_sd_deg: args.yaw_sd,
        inclination_deg: wmm.field.inclination_deg,
        field,
    };
    let q = fit_quick(&readings, &downs, &options).map_err(|e| crate::reading::fit_error(&samples, e))?;
    let _ = crate::site::site_lines(&mut wmm, field, units);
    let c = &q.calibration;
    let v = |v: &magfit::nalgebra::Vector3<f64>| [v.x, v.y, v.z];
    let unit = units.map_or("", |u| u.name());
    let report = QuickReport {
        source: samples.source.clone(),
        columns: samples.columns.clone(),
        accelerometer: magfit_io::output::AccelerometerJson {
            columns: acc.columns.clone(),
            reads: if acc.reads == crate::options::AccelReads::Down { "down" } else { "up" }.into(),
            gravity: magfit::heading::still::gravity(
                &acc.readings
                    .iter()
                    .map(|r| r.unwrap_or(magfit::nalgebra::Vector3::repeat(f64::NAN)))
                    .collect::<Vec<_>>(),
            )
            .unwrap_or(0.0),
            still: downs.len(),
            calibration: acc.calibration,
        },
        samples: q.samples,
        offset: v(&c.offset),
        matrix: std::array::from_fn(|i| std::array::from_fn(|j| c.matrix[(i, j)])),
        field: c.field,
        offset_sd: v(&q.offset_sd),
        expected: v(&q.expected),
        yaw_true_deg: args.yaw,
        yaw_magnetic_deg: magnetic,
        roll_deg: q.roll_pitch_deg[0],
        pitch_deg: q.roll_pitch_deg[1],
        spread: q.spread,
        assumed: vec![
            "the field nearly spherical (soft iron small): matrix the identity".into(),
            format!(
                "its scale right: |calibrated| reads the site's F, {} {unit}",
                magfit_io::output::sig(field)
            ),
            format!("the yaw known to ±{}° (1σ)", args.yaw_sd),
            "the magnetometer's axes the accelerometer's".into(),
        ],
        wmm,
    };
    let mut text = String::new();
    let _ = writeln!(
        text,
        "{}: {} still samples, columns {}, accelerometer {}",
        report.source,
        report.samples,
        report.columns.join(", "),
        report.accelerometer.columns.join(", ")
    );
    let _ = writeln!(
        text,
        "model     quick (fixed yaw): +x at {:.2}° true, {:.2}° magnetic (declination {:.2}°), roll {:.2}°, pitch {:.2}°",
        args.yaw, magnetic, declination, report.roll_deg, report.pitch_deg
    );
    let row =
        |a: &[f64; 3]| a.iter().map(|x| format!("{:>14}", magfit_io::output::sig(*x))).collect::<String>();
    let _ = writeln!(text, "offset    {}", row(&report.offset));
    let _ = writeln!(text, "   ± 1σ   {}  (the mean's noise, the yaw and the tilt)", row(&report.offset_sd));
    let _ = writeln!(text, "field     {} {unit} (the site's F)", magfit_io::output::sig(field));
    let _ = writeln!(text, "spread    {:.2} % of the field about the mean", report.spread * 100.0);
    let _ = writeln!(text, "assumed   {}", report.assumed.join("; "));
    Ok(Quick { report, text })
}
