//! The one place that formats results: text for people, JSON for machines.
//!
//! JSON field names are snake_case and stable; README.md documents each one.

use magfit::{Calibration, FitResult};
use serde::Serialize;
use std::fmt::Write;

/// The JSON document of `magfit fit` (also what `-o` writes and `apply` reads).
#[derive(Serialize, Debug)]
pub struct FitReport {
    /// Input file (`<stdin>` for standard input).
    pub source: String,
    /// Names of the x, y, z columns used.
    pub columns: [String; 3],
    /// Number of samples fitted.
    pub samples: usize,
    /// Model fitted: sphere, axis or ellipsoid (the chosen one for auto).
    pub model: &'static str,
    /// Whether the geometric refinement's result was kept.
    pub refined: bool,
    /// Hard-iron offset, input units.
    pub offset: [f64; 3],
    /// Correction matrix, rows.
    pub matrix: [[f64; 3]; 3],
    /// Calibrated field magnitude, input units.
    pub field: f64,
    /// RMS of |calibrated| / field − 1.
    pub residual_rms: f64,
    /// The same residual in input units (residual_rms · field).
    pub residual_rms_units: f64,
    /// What the user should know about this fit.
    pub warnings: Vec<String>,
}

impl FitReport {
    pub fn new(source: &str, columns: &[String; 3], fit: &FitResult) -> Self {
        let c = &fit.calibration;
        FitReport {
            source: source.to_string(),
            columns: columns.clone(),
            samples: fit.samples,
            model: fit.model.name(),
            refined: fit.refined,
            offset: [c.offset.x, c.offset.y, c.offset.z],
            matrix: std::array::from_fn(|r| std::array::from_fn(|k| c.matrix[(r, k)])),
            field: c.field,
            residual_rms: fit.residual_rms,
            residual_rms_units: fit.residual_rms * c.field,
            warnings: fit.warnings.iter().map(ToString::to_string).collect(),
        }
    }

    pub fn json(&self) -> String {
        serde_json::to_string_pretty(self).expect("plain data serialises") + "\n"
    }

    pub fn text(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "{}: {} samples, columns {}", self.source, self.samples, self.columns.join(", "));
        let how = if self.refined { "geometrically refined" } else { "closed form" };
        let _ = writeln!(s, "model     {} ({how})", self.model);
        let _ = writeln!(s, "offset    {}", row(&self.offset));
        for (i, r) in self.matrix.iter().enumerate() {
            let _ = writeln!(s, "{}{}", if i == 0 { "matrix    " } else { "          " }, row(r));
        }
        let _ = writeln!(s, "field     {}", num(self.field));
        let _ = writeln!(
            s,
            "residual  {:.3} % of the field ({:.6} input units RMS)",
            self.residual_rms * 100.0,
            self.residual_rms_units
        );
        let _ = writeln!(s, "apply as  calibrated = matrix · (raw − offset)");
        for w in &self.warnings {
            let _ = writeln!(s, "warning: {w}");
        }
        s
    }
}

fn num(x: f64) -> String {
    format!("{x:>12.6}")
}

fn row(r: &[f64; 3]) -> String {
    r.iter().map(|&x| num(x)).collect::<Vec<_>>().join(" ")
}

/// One calibrated sample as a CSV row: x, y, z, magnitude.
pub fn calibrated_row(out: &mut String, cal: &Calibration, raw: &magfit::nalgebra::Vector3<f64>) {
    let c = cal.apply(raw);
    let _ = writeln!(out, "{},{},{},{}", c.x, c.y, c.z, c.norm());
}
