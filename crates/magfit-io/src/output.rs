//! The one place that formats results: text for people, JSON for machines.
//!
//! JSON field names are snake_case and stable; README.md documents each one.

use crate::colour::{stdout_paint, Colour};
use magfit::judge::coverage::MissingDirection;
use magfit::judge::{Judgement, Verdict};
use magfit::FitResult;
use serde::{Deserialize, Serialize};
use std::fmt::Write;

/// The JSON document of `magfit fit` (also what `-o` writes and `apply` reads).
#[derive(Serialize, Debug, Clone)]
pub struct FitReport {
    /// Input file (`<stdin>` for standard input).
    pub source: String,
    /// Names of the x, y, z columns used.
    pub columns: [String; 3],
    /// Why those columns (named, given by --columns, or guessed).
    pub column_note: String,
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
    /// ε predicted from the fit's information matrix (`null`: undetermined).
    pub predicted_error: Option<f64>,
    /// The paper's fuzzy system's prediction of ε.
    pub fuzzy_error: f64,
    /// Share of equal-area cells holding a calibrated direction.
    pub coverage: f64,
    /// `accept` or `reject` (see `magfit judge`).
    pub verdict: Verdict,
    /// Why, for a person.
    pub reasons: Vec<String>,
    /// The largest empty regions of the sphere.
    pub missing_directions: Vec<MissingDirection>,
    /// What was left out of the fit (`null` with --keep-outliers).
    pub outliers: Option<OutliersJson>,
    /// The prediction's three parts (see `magfit judge`).
    pub prediction: Option<magfit::judge::fisher::Prediction>,
    /// What a clipped axis leaves to extrapolation, included in `predicted_error` (only
    /// when an axis saturates; see docs/json.md).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clip_extrapolation: Option<magfit::judge::clip::ClipExtrapolation>,
    /// `--inclination`, for the heading error in the text.
    #[serde(skip)]
    pub inclination: Option<f64>,
    /// The gyroscope-aided calibration's check (only with `--gyro`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gyro: Option<GyroJson>,
    /// What the rests showed (only when the file has a time column and the sensor lay
    /// still for a second or more; see docs/json.md).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rests: Option<magfit::rests::RestCheck>,
    /// Which magnetometer of several in the file (only then).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub instance: Option<usize>,
    /// The magnetometer's device id, when the file gives one (a flight log's
    /// `device_id` column).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub device_id: Option<u64>,
    /// The site's field from the World Magnetic Model (only with `--lat`, `--lon`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wmm: Option<WmmJson>,
    /// The accelerometer's part (only when the file has one).
    #[serde(flatten, default, skip_serializing_if = "Option::is_none")]
    pub heading: Option<HeadingJson>,
    /// `accel` when this calibrates an accelerometer (`--sensor accel`; absent for a
    /// magnetometer).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensor: Option<String>,
}

/// The `wmm` object: the site, the model's field there (1σ uncertainties), and the
/// fitted field against it.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct WmmJson {
    /// Degrees north.
    pub latitude_deg: f64,
    /// Degrees east.
    pub longitude_deg: f64,
    /// Metres above the WGS 84 ellipsoid.
    pub altitude_m: f64,
    /// YYYY-MM-DD.
    pub date: String,
    /// The model's F, I, D and their uncertainties.
    #[serde(flatten)]
    pub field: magfit::site::SiteField,
    /// The fitted field over F, when the input's units are known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub field_ratio: Option<f64>,
}

impl WmmJson {
    /// The line that says the date is outside the bundled models (empty when it is not).
    pub fn outside_models_line(&self) -> String {
        let f = &self.field;
        let (Some(model), Some(years)) = (&f.model_date, f.years_from_model) else { return String::new() };
        let [(y0, _), (y1, _)] = magfit::site::MODEL_SPAN;
        format!(
            "          the models cover {y0}-01-01 to {y1}-12-31: the field is {model}'s, {years:.1} years from {}; \
             each ± includes the field's drift over those years (declination {:.2}°)\n",
            self.date,
            f.declination_drift_deg.unwrap_or(0.0)
        )
    }
}

/// What the accelerometer beside the magnetometer gave: the still samples, the alignment
/// of the two sensors, the dip and the heading error predicted (flattened into the fit
/// and judge documents; docs/json.md).
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct HeadingJson {
    /// The accelerometer's columns and its still samples.
    pub accelerometer: AccelerometerJson,
    /// The magnetometer's rotation against the accelerometer (`null`: the still samples do
    /// not determine it).
    pub alignment: Option<magfit::heading::align::Alignment>,
    /// The dip measured: the mean angle of the calibrated field below the plane normal to
    /// gravity, degrees.
    pub dip_deg: Option<f64>,
    /// Its standard deviation, degrees.
    pub dip_uncertainty_deg: Option<f64>,
    /// The heading error the calibration and the alignment predict, degrees RMS over level
    /// attitudes and every heading, at the site's inclination (else the dip measured).
    pub predicted_heading_error_deg: Option<f64>,
    /// The same over tilted attitudes as well: roll and pitch of 0 and ±30° at every
    /// heading (`magfit::heading::predicted_error_tilted_deg`).
    #[serde(default)]
    pub predicted_heading_error_tilted_deg: Option<f64>,
}

/// The `accelerometer` object.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct AccelerometerJson {
    /// The x, y, z columns.
    pub columns: [String; 3],
    /// `up` (the reading at rest points up: specific force, what accelerometers measure)
    /// or `down` (the reading is gravity).
    pub reads: String,
    /// Gravity as the readings show it, in their unit (the median |a|).
    pub gravity: f64,
    /// Still samples whose calibrated field is within 2 % of the fitted one: the pairs
    /// the alignment is fitted from (still: |a| within 2 % of gravity and, with a
    /// gyroscope, a rate under 0.3 rad/s, for at least 0.25 s).
    pub still: usize,
    /// The accelerometer's own calibration its readings were calibrated with
    /// (`--acc-calibration`; absent without one).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub calibration: Option<magfit::Calibration>,
}

/// An alignment is applied only when its 95 % radius is at most this, degrees: a rotation
/// known less well turns the heading more, on average, than leaving the axes as they are
/// (the usual mounting error of chips on one board is 1–3°).
pub const ALIGNMENT_LIMIT_DEG: f64 = 3.0;

/// ArduPilot's and PX4's sensor rotations (`enum Rotation`, the same numbers 0–37 in both)
/// that are signed permutations, as the axes name of [`magfit::heading::align::axes_name`]:
/// `rotate(v)` gives the body frame's x, y, z as these of the sensor's (AP_Math
/// rotations.h and vector3.cpp; PX4 conversion/rotation.h).
const ROTATIONS: [(&str, u8, &str); 24] = [
    ("+x,+y,+z", 0, "NONE"),
    ("-y,+x,+z", 2, "YAW_90"),
    ("-x,-y,+z", 4, "YAW_180"),
    ("+y,-x,+z", 6, "YAW_270"),
    ("+x,-y,-z", 8, "ROLL_180"),
    ("+y,+x,-z", 10, "ROLL_180_YAW_90"),
    ("-x,+y,-z", 12, "PITCH_180"),
    ("-y,-x,-z", 14, "ROLL_180_YAW_270"),
    ("+x,-z,+y", 16, "ROLL_90"),
    ("+z,+x,+y", 18, "ROLL_90_YAW_90"),
    ("+x,+z,-y", 20, "ROLL_270"),
    ("-z,+x,-y", 22, "ROLL_270_YAW_90"),
    ("+z,+y,-x", 24, "PITCH_90"),
    ("-z,+y,+x", 25, "PITCH_270"),
    ("+y,-z,-x", 28, "ROLL_90_PITCH_90"),
    ("-z,-y,-x", 29, "ROLL_180_PITCH_90"),
    ("-y,+z,-x", 30, "ROLL_270_PITCH_90"),
    ("-x,-z,-y", 31, "ROLL_90_PITCH_180"),
    ("-x,+z,+y", 32, "ROLL_270_PITCH_180"),
    ("-y,-z,+x", 33, "ROLL_90_PITCH_270"),
    ("+z,-y,+x", 34, "ROLL_180_PITCH_270"),
    ("+y,+z,+x", 35, "ROLL_270_PITCH_270"),
    ("+z,-x,-y", 36, "ROLL_90_PITCH_180_YAW_90"),
    ("-z,-x,+y", 37, "ROLL_90_YAW_270"),
];

/// The firmware rotation (number, name) that is the named axes, when one is.
pub fn rotation_of(axes: &str) -> Option<(u8, &'static str)> {
    ROTATIONS.iter().find(|(a, _, _)| *a == axes).map(|&(_, n, name)| (n, name))
}

/// The `outliers` object: what a robust fit left out, per kind.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct OutliersJson {
    /// Samples left out.
    pub count: usize,
    /// Share of the samples left out.
    pub fraction: f64,
    /// One entry per kind found.
    pub kinds: Vec<FaultJson>,
}

#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct FaultJson {
    /// zeros, stuck, stuck_axis, saturated, spike, disturbance, calibration_change, drift.
    pub kind: String,
    /// Samples concerned.
    pub count: usize,
    /// `[start, end)` sample ranges, 0-based.
    pub ranges: Vec<[usize; 2]>,
    /// Size as a fraction of the field (disturbance: median departure of |B|;
    /// calibration_change, drift: how far the offset moved), else null.
    pub size: Option<f64>,
    /// Axis (x, y, z) for stuck_axis and a clipped axis, else null.
    pub axis: Option<String>,
    /// For a clipped axis, the readings it is pinned at, input units (absent otherwise).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub limits: Vec<f64>,
    /// For a clipped axis, how many of `count` are not at a limit but read beside one,
    /// while the axis was within the noise of it, and were left out with the clipped
    /// ones (absent when none).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub beside: usize,
    /// The line the text output prints.
    pub description: String,
    /// The ranges in the file's time column, `[first, last]` of each range, when it has
    /// one (absent otherwise).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub times: Option<Vec<[f64; 2]>>,
}

fn is_zero(n: &usize) -> bool {
    *n == 0
}

impl OutliersJson {
    pub fn new(o: &magfit::judge::Outliers) -> Self {
        OutliersJson {
            count: o.dropped,
            fraction: o.fraction(),
            kinds: o
                .faults
                .iter()
                .map(|f| FaultJson {
                    kind: f.kind.name().to_string(),
                    count: f.count,
                    ranges: f.ranges.iter().map(|&(a, b)| [a, b]).collect(),
                    size: f.size,
                    axis: f.axis.map(|a| ["x", "y", "z"][a].to_string()),
                    limits: f.limits.clone(),
                    beside: f.beside,
                    description: f.to_string(),
                    times: None,
                })
                .collect(),
        }
    }

    /// The same with each kind's ranges also in the time column `column` (`times[k]` for
    /// kind k), in its description too.
    pub fn with_times(mut self, column: &str, times: Vec<Vec<[f64; 2]>>) -> Self {
        for (kind, t) in self.kinds.iter_mut().zip(times) {
            if let (Some(first), Some(last)) = (t.first(), t.last()) {
                kind.description.push_str(&format!(" ({column} {}–{})", first[0], last[1]));
                kind.times = Some(t);
            }
        }
        self
    }

    fn text(&self, s: &mut String, total: usize) {
        if self.kinds.is_empty() {
            let _ = writeln!(s, "outliers  none of the {total} samples left out");
        }
        for k in &self.kinds {
            let _ = writeln!(s, "outliers  {}", k.description);
        }
    }
}

impl FitReport {
    pub fn new(
        source: &str,
        columns: &[String; 3],
        column_note: &str,
        fit: &FitResult,
        judgement: &Judgement,
    ) -> Self {
        let c = &fit.calibration;
        let j = JudgementJson::new(judgement);
        FitReport {
            source: source.to_string(),
            columns: columns.clone(),
            column_note: column_note.to_string(),
            samples: fit.samples,
            model: fit.model.name(),
            refined: fit.refined,
            offset: [c.offset.x, c.offset.y, c.offset.z],
            matrix: std::array::from_fn(|r| std::array::from_fn(|k| c.matrix[(r, k)])),
            field: c.field,
            residual_rms: fit.residual_rms,
            residual_rms_units: fit.residual_rms * c.field,
            warnings: fit.warnings.iter().map(ToString::to_string).collect(),
            predicted_error: j.predicted_error,
            fuzzy_error: j.fuzzy_error,
            coverage: j.coverage,
            verdict: j.verdict,
            reasons: j.reasons,
            missing_directions: j.missing_directions,
            outliers: j.outliers,
            prediction: j.prediction,
            clip_extrapolation: j.clip_extrapolation,
            inclination: None,
            gyro: j.gyro,
            rests: j.rests,
            instance: None,
            device_id: None,
            wmm: None,
            heading: None,
            sensor: None,
        }
    }

    pub fn json(&self) -> String {
        serde_json::to_string_pretty(self).expect("plain data serialises") + "\n"
    }

    /// A C header for a firmware.
    pub fn c_header(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "/* Magnetometer calibration by magfit {} from {} ({} samples, model {}).",
            env!("CARGO_PKG_VERSION"),
            comment_safe(&self.source),
            self.samples,
            self.model
        );
        let _ = writeln!(
            s,
            " * Units: those of the input ({}). Field strength after calibration: {:.9}.",
            self.columns.iter().map(|c| comment_safe(c)).collect::<Vec<_>>().join(", "),
            self.field
        );
        let _ = writeln!(
            s,
            " * Residual: {:.3} % of the field RMS. Verdict on the data: {}.",
            self.residual_rms * 100.0,
            verdict_word(self.verdict)
        );
        let _ = writeln!(s, " *");
        let _ = writeln!(s, " * Apply to each raw reading r[3]:");
        let _ = writeln!(s, " *   for (int i = 0; i < 3; i++)");
        let _ = writeln!(s, " *     c[i] = MAG_MATRIX[i][0] * (r[0] - MAG_OFFSET[0])");
        let _ = writeln!(s, " *          + MAG_MATRIX[i][1] * (r[1] - MAG_OFFSET[1])");
        let _ = writeln!(s, " *          + MAG_MATRIX[i][2] * (r[2] - MAG_OFFSET[2]);");
        let _ = writeln!(s, " */");
        let _ = writeln!(s, "#ifndef MAGFIT_CALIBRATION_H\n#define MAGFIT_CALIBRATION_H\n");
        let _ = writeln!(s, "static const float MAG_OFFSET[3] = {{{}}};", self.offset.map(cfloat).join(", "));
        let _ = writeln!(s, "static const float MAG_MATRIX[3][3] = {{");
        for r in &self.matrix {
            let _ = writeln!(s, "    {{{}}},", r.map(cfloat).join(", "));
        }
        let _ = writeln!(s, "}};");
        let _ = writeln!(s, "static const float MAG_FIELD = {};", cfloat(self.field));
        if let Some(r) = self.applied_alignment() {
            let _ = writeln!(
                s,
                "/* The magnetometer's rotation against the accelerometer: a calibrated vector c in the\n \
                 * accelerometer's axes is MAG_ALIGNMENT · c (the heading's frame). */"
            );
            let _ = writeln!(s, "static const float MAG_ALIGNMENT[3][3] = {{");
            for row in &r {
                let _ = writeln!(s, "    {{{}}},", row.map(cfloat).join(", "));
            }
            let _ = writeln!(s, "}};");
        }
        let _ = writeln!(s, "\n#endif /* MAGFIT_CALIBRATION_H */");
        s
    }

    /// The alignment `apply` turns the heading by ([`Alignment::applied`] at
    /// [`ALIGNMENT_LIMIT_DEG`]).
    ///
    /// [`Alignment::applied`]: magfit::heading::align::Alignment::applied
    pub fn applied_alignment(&self) -> Option<[[f64; 3]; 3]> {
        let r = self.heading.as_ref()?.alignment.as_ref()?.applied(ALIGNMENT_LIMIT_DEG)?;
        Some([0, 1, 2].map(|i| [0, 1, 2].map(|j| r[(i, j)])))
    }

    /// The `#` comment line every parameter file starts with: who made it, from what, and
    /// the verdict; `tail` follows the parentheses (the units).
    fn provenance(&self, tail: &str) -> String {
        format!(
            "# Magnetometer calibration by magfit {} from {} ({} samples, verdict {}){tail}\n",
            env!("CARGO_PKG_VERSION"),
            comment_safe(&self.source),
            self.samples,
            verdict_word(self.verdict)
        )
    }

    /// The orientation parameter (`COMPASS_ORIENT`, `CAL_MAG0_ROT`) when the still samples
    /// named axes other than the accelerometer's own, with what it assumes; a comment when
    /// they are a mirror image, which no rotation expresses.
    fn orientation(&self, name: &str, comment: &str, line: &dyn Fn(u8) -> String) -> String {
        let Some(axes) = self.heading.as_ref().and_then(|h| h.alignment.as_ref()?.axes.as_deref()) else {
            return String::new();
        };
        if axes == "+x,+y,+z" {
            return String::new();
        }
        match rotation_of(axes) {
            Some((n, rotation)) => format!(
                "{}{comment} the magnetometer's axes {axes} are the accelerometer's x, y, z: ROTATION_{rotation}, for \
                 readings as the driver delivers them (a log's readings may already be rotated by the {name} in \
                 force: then combine the two)\n",
                line(n)
            ),
            None => format!(
                "{comment} the magnetometer's axes {axes} are a mirror image of the accelerometer's: no {name} \
                 expresses that; check the wiring or the driver's axes\n"
            ),
        }
    }

    /// An ArduPilot parameter file (with a warning past [`COMPASS_OFFS_MAX`]). ArduPilot corrects a reading `m` (milligauss) as
    /// `m += COMPASS_OFS; m = M · m` with `M` symmetric, diagonal COMPASS_DIA and
    /// off-diagonal COMPASS_ODI = (xy, xz, yz) (`AP_Compass_Backend::correct_field`):
    /// so `OFS = −offset` in milligauss and `M` is magfit's matrix, which keeps the units.
    pub fn ardupilot_params(&self, gauss_per_unit: f64) -> String {
        let mg = gauss_per_unit * 1000.0;
        let m = &self.matrix;
        let mut s = String::new();
        s.push_str(&self.provenance(". Units: milligauss."));
        // The first compass's parameters are COMPASS_OFS_X…, the second's COMPASS_OFS2_X…
        let n = match self.instance.unwrap_or(0) {
            0 => String::new(),
            k => (k + 1).to_string(),
        };
        for (k, axis) in ["X", "Y", "Z"].iter().enumerate() {
            let _ = writeln!(s, "COMPASS_OFS{n}_{axis},{}", pfloat(-self.offset[k] * mg));
        }
        for (k, axis) in ["X", "Y", "Z"].iter().enumerate() {
            let _ = writeln!(s, "COMPASS_DIA{n}_{axis},{}", pfloat(m[k][k]));
        }
        for (axis, (i, j)) in [("X", (0, 1)), ("Y", (0, 2)), ("Z", (1, 2))] {
            let _ = writeln!(s, "COMPASS_ODI{n}_{axis},{}", pfloat(m[i][j]));
        }
        let largest = self.offset.iter().fold(0.0_f64, |a, o| a.max((o * mg).abs()));
        if largest > COMPASS_OFFS_MAX {
            let _ = writeln!(
                s,
                "# warning: an offset of {} mG is past COMPASS_OFFS_MAX (1800 by default): ArduPilot refuses to \
                 arm with \"compass offsets too high\" unless COMPASS_OFFS_MAX is raised; offsets this large \
                 usually mean steel or a magnet close to the compass",
                pfloat(largest.round())
            );
        }
        let k = n.clone();
        s += &self.orientation(&format!("COMPASS_ORIENT{n}"), "#", &|r| format!("COMPASS_ORIENT{k},{r}\n"));
        s
    }

    /// PX4 parameters in QGroundControl's parameter file format (vehicle, component, name,
    /// value, type 9 = float). PX4 corrects a reading `m` (gauss) as `S · (m − OFF)` with
    /// `S` symmetric, diagonal CAL_MAG0_{X,Y,Z}SCALE and off-diagonal CAL_MAG0_{X,Y,Z}ODIAG
    /// = (xy, xz, yz) (`calibration::Magnetometer`): `OFF = offset` in gauss, `S` the matrix.
    pub fn px4_params(&self, gauss_per_unit: f64) -> String {
        let m = &self.matrix;
        let n = self.instance.unwrap_or(0);
        let mut s = String::new();
        s.push_str(&self.provenance(". Units: gauss."));
        let _ = writeln!(s, "# Vehicle-Id\tComponent-Id\tName\tValue\tType");
        let mut param = |name: String, value: f64| {
            let _ = writeln!(s, "1\t1\t{name}\t{}\t9", pfloat(value));
        };
        for (k, axis) in ["X", "Y", "Z"].iter().enumerate() {
            param(format!("CAL_MAG{n}_{axis}OFF"), self.offset[k] * gauss_per_unit);
        }
        for (k, axis) in ["X", "Y", "Z"].iter().enumerate() {
            param(format!("CAL_MAG{n}_{axis}SCALE"), m[k][k]);
        }
        for (axis, (i, j)) in [("X", (0, 1)), ("Y", (0, 2)), ("Z", (1, 2))] {
            param(format!("CAL_MAG{n}_{axis}ODIAG"), m[i][j]);
        }
        match self.device_id {
            Some(id) => {
                let _ = writeln!(s, "1\t1\tCAL_MAG{n}_ID\t{id}\t6");
                let _ = writeln!(
                    s,
                    "# CAL_MAG{n}_ID is the device id the file gives for this compass: PX4 applies these only to \
                     the compass whose id it holds; keep the vehicle's CAL_MAG{n}_ROT"
                );
            }
            None => {
                let _ = writeln!(
                    s,
                    "# CAL_MAG{n}_ID is not written: PX4 applies these only to the compass whose device id it holds, \
                     and treats a compass without a matching id as uncalibrated; keep the vehicle's CAL_MAG{n}_ID (param \
                     show CAL_MAG{n}_ID; sensor_mag's device_id in a log) and CAL_MAG{n}_ROT"
                );
            }
        }
        s += &self
            .orientation(&format!("CAL_MAG{n}_ROT"), "#", &|r| format!("1\t1\tCAL_MAG{n}_ROT\t{r}\t6\n"));
        s
    }

    /// ROS 2 parameters (YAML) for the `phidgets_spatial` driver, which hands them to the
    /// Phidget's compass correction: `x' = F·(g0 (x − o0) + T0 (y − o1) + T1 (z − o2))`,
    /// `y' = F·(T2 (x − o0) + g1 (y − o1) + T3 (z − o2))`, `z' = F·(T4 (x − o0) + T5 (y − o1)
    /// + g2 (z − o2))` in gauss (libphidget22's `getCorrectedField`): `F` the field, `o` the
    /// offset, the gains and `T` the matrix divided by `F`, row by row.
    pub fn ros_params(&self, gauss_per_unit: f64) -> String {
        let f = self.field * gauss_per_unit;
        let m = |i: usize, j: usize| self.matrix[i][j] / f;
        let mut s = String::new();
        s.push_str(&self.provenance(", for phidgets_spatial. Units: gauss."));
        let _ = writeln!(s, "/**:\n  ros__parameters:");
        let _ = writeln!(s, "    cc_mag_field: {}", pfloat(f));
        for k in 0..3 {
            let _ = writeln!(s, "    cc_offset{k}: {}", pfloat(self.offset[k] * gauss_per_unit));
        }
        for k in 0..3 {
            let _ = writeln!(s, "    cc_gain{k}: {}", pfloat(m(k, k)));
        }
        for (k, (i, j)) in [(0, 1), (0, 2), (1, 0), (1, 2), (2, 0), (2, 1)].into_iter().enumerate() {
            let _ = writeln!(s, "    cc_t{k}: {}", pfloat(m(i, j)));
        }
        s
    }

    /// Rust constants for a firmware.
    pub fn rust_source(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "// Magnetometer calibration by magfit {} from {} ({} samples, model {}).",
            env!("CARGO_PKG_VERSION"),
            comment_safe(&self.source),
            self.samples,
            self.model
        );
        let _ = writeln!(
            s,
            "// Units: those of the input. Residual {:.3} % of the field RMS; verdict on the data: {}.",
            self.residual_rms * 100.0,
            verdict_word(self.verdict)
        );
        let _ = writeln!(
            s,
            "// Apply: calibrated[i] = sum over j of MAG_MATRIX[i][j] * (raw[j] - MAG_OFFSET[j])."
        );
        let _ = writeln!(s, "pub const MAG_OFFSET: [f32; 3] = [{}];", self.offset.map(rfloat).join(", "));
        let _ = writeln!(s, "pub const MAG_MATRIX: [[f32; 3]; 3] = [");
        for r in &self.matrix {
            let _ = writeln!(s, "    [{}],", r.map(rfloat).join(", "));
        }
        let _ = writeln!(s, "];");
        let _ = writeln!(s, "/// Calibrated field magnitude, input units.");
        let _ = writeln!(s, "pub const MAG_FIELD: f32 = {};", rfloat(self.field));
        if let Some(r) = self.applied_alignment() {
            let _ = writeln!(
                s,
                "/// The magnetometer's rotation against the accelerometer: a calibrated vector `c` in the\n\
                 /// accelerometer's axes is `MAG_ALIGNMENT · c` (the heading's frame)."
            );
            let _ = writeln!(s, "pub const MAG_ALIGNMENT: [[f32; 3]; 3] = [");
            for row in &r {
                let _ = writeln!(s, "    [{}],", row.map(rfloat).join(", "));
            }
            let _ = writeln!(s, "];");
        }
        s
    }

    pub fn text(&self) -> String {
        let mut s = String::new();
        let total = self.samples + self.outliers.as_ref().map_or(0, |o| o.count);
        let _ = writeln!(
            s,
            "{}: {total} samples, columns {} ({})",
            self.source,
            self.columns.join(", "),
            self.column_note
        );
        let how = if self.refined { "geometrically refined" } else { "closed form" };
        let _ = writeln!(s, "model     {} ({how})", self.model);
        let _ = writeln!(s, "offset    {}", row(&self.offset));
        for (i, r) in self.matrix.iter().enumerate() {
            let _ = writeln!(s, "{}{}", if i == 0 { "matrix    " } else { "          " }, row(r));
        }
        let _ = writeln!(s, "field     {}", num(self.field));
        let _ = writeln!(
            s,
            "residual  {:.3} % of the field ({} input units RMS)",
            self.residual_rms * 100.0,
            sig(self.residual_rms_units)
        );
        let _ = writeln!(s, "apply as  calibrated = matrix · (raw − offset)");
        for w in &self.warnings {
            let _ = writeln!(s, "warning: {w}");
        }
        if let Some(o) = &self.outliers {
            o.text(&mut s, self.samples + o.count);
        }
        judgement_text(
            &mut s,
            &error_line(self.predicted_error, self.inclination, self.fuzzy_error, self.coverage),
            self.verdict,
            &self.reasons,
            &self.missing_directions,
        );
        s
    }
}

/// A C `float` literal with the precision a float holds.
fn cfloat(x: f64) -> String {
    format!("{x:.9e}f")
}

/// A parameter value: as many digits as a float holds, no exponent the tools cannot read.
fn pfloat(x: f64) -> String {
    let s = format!("{x:.9}");
    let s = s.trim_end_matches('0');
    s.strip_suffix('.').unwrap_or(s).to_string()
}

/// A Rust `f32` literal.
fn rfloat(x: f64) -> String {
    format!("{x:.9e}")
}

/// Text safe inside a C or Rust comment: no comment terminators, no line breaks.
fn comment_safe(s: &str) -> String {
    s.replace("*/", "* /").replace(['\n', '\r'], " ")
}

/// A number for people, with seven significant digits whatever its units: fixed notation
/// from 0.001 to 10⁷, scientific outside (a field of 4.2e-5 T keeps its digits).
pub fn sig(x: f64) -> String {
    const DIGITS: i32 = 7;
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let magnitude = x.abs().log10().floor() as i32;
    if (-3..7).contains(&magnitude) {
        format!("{x:.*}", (DIGITS - 1 - magnitude).max(0) as usize)
    } else {
        format!("{x:.*e}", (DIGITS - 1) as usize)
    }
}

fn num(x: f64) -> String {
    format!("{:>13}", sig(x))
}

fn row(r: &[f64; 3]) -> String {
    r.iter().map(|&x| num(x)).collect::<Vec<_>>().join(" ")
}

/// One judgement in JSON (`J` in README): the core's judgement with the sample count of
/// its range, its indices flattened into it, and what was left out described.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct JudgementJson {
    pub start: usize,
    pub end: usize,
    pub samples: usize,
    /// The paper's X, Y, Z and their normalisation, as the core computes them.
    #[serde(flatten)]
    pub indices: magfit::judge::indices::Indices,
    pub fuzzy_error: f64,
    /// `null` when the data do not determine the calibration at all.
    pub predicted_error: Option<f64>,
    /// The statistical prediction's three parts (`null` with `predicted_error`).
    pub prediction: Option<magfit::judge::fisher::Prediction>,
    /// What a clipped axis leaves to extrapolation, included in `predicted_error` (only
    /// when an axis saturates; see docs/json.md).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clip_extrapolation: Option<magfit::judge::clip::ClipExtrapolation>,
    pub coverage: f64,
    pub missing_directions: Vec<MissingDirection>,
    pub verdict: Verdict,
    pub reasons: Vec<String>,
    /// What a robust fit left out (overall judgement only; absent otherwise).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub outliers: Option<OutliersJson>,
    /// The gyroscope-aided calibration's check (only with `--gyro`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gyro: Option<GyroJson>,
    /// What the rests showed (only when the file has a time column and the sensor lay
    /// still for a second or more; see docs/json.md).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rests: Option<magfit::rests::RestCheck>,
}

/// ArduPilot's default COMPASS_OFFS_MAX, milligauss: it will not arm with a larger offset.
pub const COMPASS_OFFS_MAX: f64 = 1800.0;

/// What the gyroscope showed (`magfit::judge::GyroCheck`).
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct GyroJson {
    pub samples: usize,
    pub segments: usize,
    pub lag_s: f64,
    /// RMS vector residual, input units.
    pub residual_rms_units: f64,
    /// rad/s; `null` when the sensor was never still.
    pub gyro_bias: Option<[f64; 3]>,
    /// The segments' field strengths' RMS spread, a fraction.
    pub field_spread: f64,
    /// The magnetometer's calibrated axes to the gyroscope's, w, x, y, z.
    pub alignment: [f64; 4],
    /// ε of the magnitude-only fit against this one.
    pub blind_difference: Option<f64>,
}

impl GyroJson {
    pub fn new(g: &magfit::judge::GyroCheck) -> Self {
        let q = g.alignment.quaternion();
        GyroJson {
            samples: g.samples,
            segments: g.segments,
            lag_s: g.lag,
            residual_rms_units: g.residual_rms,
            gyro_bias: g.gyro_bias.map(|b| [b.x, b.y, b.z]),
            field_spread: g.field_spread,
            alignment: [q.w, q.i, q.j, q.k],
            blind_difference: g.blind_difference,
        }
    }
}

impl JudgementJson {
    pub fn new(j: &Judgement) -> Self {
        JudgementJson {
            start: j.start,
            end: j.end,
            samples: j.end - j.start,
            indices: j.indices,
            fuzzy_error: j.fuzzy_error,
            predicted_error: j.predicted_error,
            prediction: j.prediction,
            clip_extrapolation: j.clip,
            coverage: j.coverage,
            missing_directions: j.missing_directions.clone(),
            verdict: j.verdict,
            reasons: j.reasons.clone(),
            outliers: j.outliers.as_ref().map(OutliersJson::new),
            gyro: j.gyro.as_ref().map(GyroJson::new),
            rests: j.rests.clone(),
        }
    }
}

/// The JSON document of `magfit judge`.
#[derive(Serialize, Debug, Clone)]
pub struct JudgeReport {
    /// The input file (`<stdin>` for standard input).
    pub source: String,
    pub overall: JudgementJson,
    pub windows: Vec<JudgementJson>,
    /// `--inclination`, for the heading error in the text.
    #[serde(skip)]
    pub inclination: Option<f64>,
    /// Which magnetometer of several in the file (only then).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub instance: Option<usize>,
    /// The site's field (only with `--lat`, `--lon`), as in the fit document.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wmm: Option<WmmJson>,
    /// The accelerometer's part of the whole recording, as in the fit document.
    #[serde(flatten, default, skip_serializing_if = "Option::is_none")]
    pub heading: Option<HeadingJson>,
}

/// The heading error a full-sphere error `e` means: ε tilts the horizontal part of the
/// field by about ε radians where the field is horizontal, by ε / cos(inclination)
/// elsewhere. Without an inclination, the least it can be.
pub fn heading_text(e: f64, inclination: Option<f64>) -> String {
    let least = e.to_degrees();
    match inclination {
        Some(i) => {
            let at = (e / i.to_radians().cos().abs().max(1e-3)).to_degrees();
            format!(" (about {at:.2}° of heading at inclination {i}°; ≥ {least:.2}° anywhere)")
        }
        None => format!(" (≥ {least:.2}° of heading)"),
    }
}

/// The verdict word, green or red on a terminal.
fn coloured_verdict(v: Verdict) -> String {
    let colour = if v == Verdict::Accept { Colour::Green } else { Colour::Red };
    stdout_paint(verdict_word(v), colour)
}

pub fn verdict_word(v: Verdict) -> &'static str {
    match v {
        Verdict::Accept => "ACCEPT",
        Verdict::Reject => "REJECT",
    }
}

/// A fraction as a percentage for people; beyond 1000 % the digits mean nothing.
pub fn pct(x: f64) -> String {
    if x >= 10.0 {
        ">1000 %".to_string()
    } else {
        format!("{:.2} %", x * 100.0)
    }
}

/// The first line of a judgement for people: the predictions and the coverage.
fn error_line(predicted: Option<f64>, inclination: Option<f64>, fuzzy: f64, coverage: f64) -> String {
    let heading = predicted.filter(|p| *p < 1.0).map_or(String::new(), |p| heading_text(p, inclination));
    let predicted = predicted.map_or("undetermined".to_string(), pct);
    format!(
        "error     predicted {predicted}{heading}   fuzzy {}   coverage {:.0} %",
        pct(fuzzy),
        coverage * 100.0
    )
}

/// The predictions, verdict, reasons and missing directions, for people.
fn judgement_text(
    s: &mut String,
    error: &str,
    verdict: Verdict,
    reasons: &[String],
    missing: &[MissingDirection],
) {
    let _ = writeln!(s, "{error}");
    let _ = writeln!(s, "verdict   {}", coloured_verdict(verdict));
    for r in reasons {
        let _ = writeln!(s, "  - {r}");
    }
    for m in missing {
        let d = m.direction;
        let _ = writeln!(s, "missing   ({:+.2}, {:+.2}, {:+.2}): {}", d[0], d[1], d[2], m.advice);
    }
}

impl JudgeReport {
    /// `columns` says which columns were read and why, for the first line.
    pub fn text(&self, source: &str, columns: &str) -> String {
        let o = &self.overall;
        let mut s = String::new();
        let _ = writeln!(s, "{source}: {} samples, columns {columns}", o.samples);
        let _ = writeln!(
            s,
            "indices   X {} empty bins of 648 ({:.3})   Y span {} ({:.3})   Z hull {} ({:.3})",
            o.indices.x_empty_bins,
            o.indices.x_norm,
            sig(o.indices.y_span),
            o.indices.y_norm,
            sig(o.indices.z_hull_volume),
            o.indices.z_norm
        );
        if let Some(out) = &o.outliers {
            out.text(&mut s, o.samples);
        }
        judgement_text(
            &mut s,
            &error_line(o.predicted_error, self.inclination, o.fuzzy_error, o.coverage),
            o.verdict,
            &o.reasons,
            &o.missing_directions,
        );
        if !self.windows.is_empty() {
            let _ = writeln!(s, "\nwindows");
            let _ = writeln!(
                s,
                "{:>7} {:>7} {:>6} {:>6} {:>6} {:>10} {:>12} {:>9}  verdict",
                "start", "end", "X", "Y", "Z", "fuzzy", "predicted", "coverage"
            );
            for w in &self.windows {
                let _ = writeln!(
                    s,
                    "{:>7} {:>7} {:>6.3} {:>6.3} {:>6.3} {:>10} {:>12} {:>8.0}%  {}",
                    w.start,
                    w.end,
                    w.indices.x_norm,
                    w.indices.y_norm,
                    w.indices.z_norm,
                    pct(w.fuzzy_error),
                    w.predicted_error.map_or("undetermined".to_string(), pct),
                    w.coverage * 100.0,
                    coloured_verdict(w.verdict)
                );
            }
        }
        s
    }
}

/// The JSON document of `magfit fit --orientation`: the orientation-aided calibration
/// (what `magfit apply` reads: `offset`, `matrix`, `field`), the mounting, the world's
/// field and its gradient, and how far the blind fit of the same file is from it.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct OrientedReport {
    /// Input file.
    pub source: String,
    /// The magnetometer's columns.
    pub columns: [String; 3],
    /// The reference orientation's columns (W, X, Y, Z).
    pub orientation_columns: Vec<String>,
    /// Rows read.
    pub rows: usize,
    /// Fresh readings paired with a reference and fitted.
    pub samples: usize,
    /// The readings' lag behind the reference, seconds.
    pub lag_s: f64,
    /// Whether the lag was found (else given).
    pub lag_found: bool,
    /// Hard-iron offset, input units.
    pub offset: [f64; 3],
    /// Correction matrix, rows: symmetric positive definite, determinant 1.
    pub matrix: [[f64; 3]; 3],
    /// Calibrated field magnitude, input units.
    pub field: f64,
    /// The rotation from the magnetometer's calibrated axes to the reference's sensor
    /// frame, as a unit quaternion W, X, Y, Z.
    pub alignment: [f64; 4],
    /// Its angle, degrees.
    pub alignment_deg: f64,
    /// The world's field at the mean position, input units, in the reference's world frame.
    pub field_world: [f64; 3],
    /// The gradient, input units per metre, rows (`null` without positions).
    pub gradient: Option<[[f64; 3]; 3]>,
    /// RMS of the vector residual, input units.
    pub residual_rms_units: f64,
    /// ε of the same fit of each half in time of the rows fitted against this one: how
    /// well the reference's turning determines it (`null` in JSON where a half cannot be fitted).
    pub halves: [f64; 2],
    /// The full-sphere vector error ε of `magfit fit` of the whole file (no reference)
    /// against this calibration, its own prediction and verdict.
    pub blind: Option<BlindJson>,
}

/// The blind fit of the same file, against the reference's calibration.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct BlindJson {
    /// Its ε against the orientation-aided calibration.
    pub vector_error: f64,
    /// What it predicted of itself.
    pub predicted_error: Option<f64>,
    /// Its verdict.
    pub verdict: Verdict,
}

impl OrientedReport {
    /// The document, pretty-printed.
    pub fn json(&self) -> String {
        serde_json::to_string_pretty(self).expect("plain data serialises") + "\n"
    }

    /// For people.
    pub fn text(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "{}: {} rows, {} fresh readings of columns {} paired with the orientation in {} (lag {:.2} ms, {})",
            self.source,
            self.rows,
            self.samples,
            self.columns.join(", "),
            self.orientation_columns.join(", "),
            self.lag_s * 1e3,
            if self.lag_found { "found" } else { "given" }
        );
        let parts = if self.gradient.is_some() { "with the field's gradient" } else { "uniform field" };
        let _ = writeln!(s, "model     orientation-aided ({parts}): no sphere needed");
        let _ = writeln!(s, "offset    {}", row(&self.offset));
        for (k, r) in self.matrix.iter().enumerate() {
            let _ = writeln!(s, "{}{}", if k == 0 { "matrix    " } else { "          " }, row(r));
        }
        let _ = writeln!(s, "field     {}", num(self.field).trim_start());
        let a = self.alignment;
        let axis = Vector3Like([a[1], a[2], a[3]]).unit();
        let _ = writeln!(
            s,
            "mounting  {:.2}° about ({:+.2}, {:+.2}, {:+.2}): the magnetometer's axes in the reference's sensor frame",
            self.alignment_deg, axis[0], axis[1], axis[2]
        );
        let w = self.field_world;
        let _ = writeln!(
            s,
            "world     field ({}, {}, {}) in the reference's world frame",
            sig(w[0]),
            sig(w[1]),
            sig(w[2])
        );
        if let Some(g) = &self.gradient {
            let norm = g.iter().flatten().map(|x| x * x).sum::<f64>().sqrt();
            let _ = writeln!(
                s,
                "gradient  {} input units per metre ({} of the field per metre)",
                sig(norm),
                pct(norm / self.field)
            );
        }
        let _ = writeln!(
            s,
            "residual  {} input units RMS ({} of the field)",
            sig(self.residual_rms_units),
            pct(self.residual_rms_units / self.field)
        );
        let _ = writeln!(
            s,
            "halves    the two halves in time, fitted alike, are {} and {} off this calibration{}",
            pct(self.halves[0]),
            pct(self.halves[1]),
            if self.halves.iter().any(|&h| h.is_nan() || h >= 0.05) {
                ": the reference's turning does not determine this calibration"
            } else {
                ""
            }
        );
        let _ = writeln!(s, "apply as  calibrated = matrix · (raw − offset)");
        if let Some(b) = &self.blind {
            let _ = writeln!(
                s,
                "blind fit magfit fit of the whole file is {} off this calibration; it predicted {} and says {}",
                pct(b.vector_error),
                b.predicted_error.map_or("nothing".to_string(), pct),
                verdict_word(b.verdict)
            );
        }
        s
    }
}

/// Three numbers as a direction.
struct Vector3Like([f64; 3]);

impl Vector3Like {
    fn unit(&self) -> [f64; 3] {
        let n = self.0.iter().map(|x| x * x).sum::<f64>().sqrt();
        if n > 0.0 {
            self.0.map(|x| x / n)
        } else {
            [0.0, 0.0, 1.0]
        }
    }
}

#[cfg(test)]
mod tests {
    use super::ROTATIONS;
    use magfit::nalgebra::Rotation3;

    /// Each entry's axes are the matrix its name's Euler angles make as both firmwares
    /// build it, `Rz(yaw)·Ry(pitch)·Rx(roll)`, and the 24 are the 24 proper permutations.
    #[test]
    fn the_rotation_table_is_the_firmwares_euler_angles() {
        let mut seen = Vec::new();
        for (axes, _, name) in ROTATIONS {
            let angle = |axis: &str| {
                let parts: Vec<&str> = name.split('_').collect();
                parts
                    .windows(2)
                    .find(|w| w[0] == axis)
                    .map_or(0.0, |w| w[1].parse::<f64>().unwrap().to_radians())
            };
            let m = Rotation3::from_euler_angles(angle("ROLL"), angle("PITCH"), angle("YAW")).into_inner();
            let p = magfit::heading::align::parse_axes(axes).unwrap();
            assert!((m - p).norm() < 1e-12, "{name}: {axes} is not {m}");
            assert!(!seen.contains(&axes));
            seen.push(axes);
        }
    }
}

/// `magfit fit --vehicle`: a level-turn calibration (`magfit::fit::planar`) with what the
/// data determine and what is assumed (docs/vehicle.md).
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct PlanarReport {
    /// Input file.
    pub source: String,
    /// The magnetometer's columns.
    pub columns: [String; 3],
    /// Samples fitted.
    pub samples: usize,
    /// Hard-iron offset, input units.
    pub offset: [f64; 3],
    /// Correction matrix, rows: symmetric positive definite, determinant 1 unless a field
    /// strength is known.
    pub matrix: [[f64; 3]; 3],
    /// Calibrated field magnitude, input units.
    pub field: f64,
    /// `accept` or `reject`.
    pub verdict: Verdict,
    /// Why, and what to do: in turns, never in tumbling.
    pub reasons: Vec<String>,
    /// The heading error predicted, degrees RMS over level attitudes and every heading,
    /// without its constant part.
    pub predicted_heading_error_deg: f64,
    /// The level-turn fit.
    pub planar: PlanarJson,
    /// The site, with `--lat --lon`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wmm: Option<WmmJson>,
    /// The deviation curve against `--heading-column`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub deviation: Option<DeviationJson>,
    /// The accelerometer as the fit read it (`apply` reads it the same way): its columns,
    /// `reads`, and its own calibration when one was given.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub accelerometer: Option<AccelerometerJson>,
}

/// The `deviation` object: `δ(ψ) = A + B sin ψ + C cos ψ + D sin 2ψ + E cos 2ψ`, added to
/// the compass's heading `ψ` to give the reference's.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct DeviationJson {
    /// The reference's column.
    pub column: String,
    /// A, B, C, D, E, degrees.
    pub coefficients_deg: [f64; 5],
    /// RMS of the reference against the corrected compass, degrees.
    pub residual_rms_deg: f64,
    /// RMS of the reference against the compass before, degrees.
    pub before_rms_deg: f64,
    /// Pairs fitted.
    pub pairs: usize,
    /// The card: compass heading and its deviation, every 30°.
    pub card: Vec<[f64; 2]>,
}

/// What the documents of the other paths (level turns, the vehicle's attitude) give the
/// firmware formats, which are written from a [`FitReport`].
pub struct Parts<'a> {
    pub source: &'a str,
    pub columns: &'a [String; 3],
    pub column_note: &'a str,
    pub samples: usize,
    pub model: &'static str,
    pub offset: [f64; 3],
    pub matrix: [[f64; 3]; 3],
    pub field: f64,
    /// A share of the field.
    pub residual_rms: f64,
    pub coverage: f64,
    pub verdict: Verdict,
    pub reasons: &'a [String],
}

impl FitReport {
    /// A fit document of a calibration made by another path: nothing of the 3-D path's
    /// judgement (prediction, outliers, missing directions, heading).
    pub fn of_calibration(p: Parts<'_>) -> FitReport {
        FitReport {
            source: p.source.to_string(),
            columns: p.columns.clone(),
            column_note: p.column_note.to_string(),
            samples: p.samples,
            model: p.model,
            refined: true,
            offset: p.offset,
            matrix: p.matrix,
            field: p.field,
            residual_rms: p.residual_rms,
            residual_rms_units: p.residual_rms * p.field,
            warnings: Vec::new(),
            predicted_error: None,
            fuzzy_error: 0.0,
            coverage: p.coverage,
            verdict: p.verdict,
            reasons: p.reasons.to_vec(),
            missing_directions: Vec::new(),
            outliers: None,
            prediction: None,
            clip_extrapolation: None,
            inclination: None,
            gyro: None,
            rests: None,
            instance: None,
            device_id: None,
            wmm: None,
            heading: None,
            sensor: None,
        }
    }
}

/// The `planar` object.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct PlanarJson {
    /// Why this path: `--vehicle`, `level accelerometer` (95 % of the samples within 20° of
    /// level) or `planar data` (the readings on one plane).
    pub chosen_by: String,
    /// The compass's mounting given (`--mount`): down and forward are its `Qᵀ·z`, `Qᵀ·x`;
    /// `apply` takes the heading of its forward.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mount: Option<RotationJson>,
    /// The parameters the drive determines.
    pub estimated: Vec<String>,
    /// The parameters set from a prior, and from which.
    pub assumed: Vec<String>,
    /// RMS pitch and roll of the drive (with an accelerometer), or the readings' spread out
    /// of their plane (without), degrees.
    pub tilt_deg: f64,
    /// The turning axis, down, in the sensor's axes: the accelerometer's mean down, else the
    /// normal of the readings' plane with the sign of the sensor's axis nearest it.
    pub down: [f64; 3],
    /// Whether `down` came from the accelerometer.
    pub down_from_gravity: bool,
    /// The accelerometer's columns, when there is one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub accelerometer: Option<[String; 3]>,
    /// The largest arc of heading with no sample, degrees.
    pub largest_gap_deg: f64,
    /// Degrees turned clockwise and anticlockwise (seen from above, with gravity).
    pub turned_deg: [f64; 2],
    /// RMS residual, a share of the horizontal field.
    pub residual_rms: f64,
    /// The halves' disagreement (χ² per parameter; the covariance is widened by it when over 1).
    pub halves_chi2: f64,
    /// The magnetometer's rotation against the accelerometer found from the pitch and roll
    /// (part of the calibration: `apply` turns by it): `matrix` (rows, magnetometer →
    /// accelerometer), `angle_deg`, and the 95 % radii of its tilt and its yaw.
    pub alignment: PlanarAlignmentJson,
}

/// `planar.alignment`.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct PlanarAlignmentJson {
    /// Rows: magnetometer's calibrated axes → accelerometer's.
    pub matrix: [[f64; 3]; 3],
    /// Its angle, degrees.
    pub angle_deg: f64,
    /// The 95 % radius of its tilt (about the axes in the plane), degrees.
    pub tilt_uncertainty_deg: f64,
    /// The 95 % radius of its yaw (about the turning axis), degrees: a constant of the
    /// heading when level; 180 when the drive did not show it (held at zero).
    pub yaw_uncertainty_deg: f64,
}

impl PlanarReport {
    /// The same calibration as a [`FitReport`], for the firmware formats (`model`
    /// `planar`; the residual is a share of the horizontal field).
    pub fn as_fit_report(&self) -> FitReport {
        FitReport::of_calibration(Parts {
            source: &self.source,
            columns: &self.columns,
            column_note: "level turns",
            samples: self.samples,
            model: "planar",
            offset: self.offset,
            matrix: self.matrix,
            field: self.field,
            residual_rms: self.planar.residual_rms,
            coverage: 1.0 - self.planar.largest_gap_deg / 360.0,
            verdict: self.verdict,
            reasons: &self.reasons,
        })
    }

    /// The document, pretty-printed.
    pub fn json(&self) -> String {
        serde_json::to_string_pretty(self).expect("plain data serialises") + "\n"
    }

    /// For people.
    pub fn text(&self) -> String {
        let p = &self.planar;
        let mut s = String::new();
        let _ = writeln!(
            s,
            "{}: {} samples, columns {}{}",
            self.source,
            self.samples,
            self.columns.join(", "),
            p.accelerometer.as_ref().map_or(String::new(), |a| format!(", accelerometer {}", a.join(", ")))
        );
        let why = match p.chosen_by.as_str() {
            "--vehicle" => "--vehicle",
            "level accelerometer" => "the accelerometer stayed level",
            _ => "the samples lie on one plane",
        };
        let _ = writeln!(
            s,
            "model     level turns ({why}): turned {:.0}° clockwise and {:.0}° anticlockwise, pitch and roll {:.1}° RMS",
            p.turned_deg[0], p.turned_deg[1], p.tilt_deg
        );
        let _ = writeln!(s, "offset    {}", row(&self.offset));
        for (k, r) in self.matrix.iter().enumerate() {
            let _ = writeln!(s, "{}{}", if k == 0 { "matrix    " } else { "          " }, row(r));
        }
        let _ = writeln!(s, "field     {}", num(self.field).trim_start());
        let _ = writeln!(s, "estimated {}", p.estimated.join(", "));
        let _ = writeln!(s, "assumed   {}", p.assumed.join("; "));
        if p.down_from_gravity {
            let a = &p.alignment;
            let yaw = match a.yaw_uncertainty_deg < 90.0 {
                true => format!("yaw ± {:.2}°", a.yaw_uncertainty_deg),
                false => "yaw not determined".into(),
            };
            let _ = writeln!(
                s,
                "alignment {:.2}° (tilt ± {:.2}°, {yaw}; 95 %): the magnetometer's rotation against the accelerometer, from the pitch and roll",
                a.angle_deg, a.tilt_uncertainty_deg
            );
        }
        let _ = writeln!(
            s,
            "residual  {} of the horizontal field (halves χ² {:.1}); largest gap in heading {:.0}°",
            pct(p.residual_rms),
            p.halves_chi2,
            p.largest_gap_deg
        );
        let e = self.predicted_heading_error_deg;
        let _ = writeln!(
            s,
            "heading   {} RMS predicted over level turns, every heading (without the constant part: the compass's yaw on the vehicle)",
            if e <= 90.0 { format!("{e:.2}°") } else { "more than 90°".into() }
        );
        if let Some(d) = &self.deviation {
            let [a, b, c, dd, e] = d.coefficients_deg;
            let _ = writeln!(
                s,
                "deviation {:.2}° RMS against {} after the curve (before {:.2}°, {} pairs): A {a:+.2}° B {b:+.2}° C {c:+.2}° D {dd:+.2}° E {e:+.2}°",
                d.residual_rms_deg, d.column, d.before_rms_deg, d.pairs
            );
            for half in d.card.chunks(6) {
                let cells: Vec<String> = half.iter().map(|[h, v]| format!("{h:03.0}° {v:+6.2}°")).collect();
                let _ = writeln!(s, "card      {}", cells.join("   "));
            }
        }
        let _ = writeln!(s, "verdict   {}", coloured_verdict(self.verdict));
        for r in &self.reasons {
            let _ = writeln!(s, "          {r}");
        }
        s
    }
}

/// The attitude-aided calibration's document (`fit --attitude`; docs/attitude.md):
/// against the field the vehicle's own attitude says the compass should have read.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct AttitudeReport {
    /// Input file.
    pub source: String,
    /// The magnetometer's columns.
    pub columns: [String; 3],
    /// The magnetometer of a file of several (`--instance`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub instance: Option<usize>,
    /// Its device id, when the file gives one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub device_id: Option<u64>,
    /// Samples fitted (those with an attitude).
    pub samples: usize,
    /// Hard-iron offset, input units (the readings' axes).
    pub offset: [f64; 3],
    /// Correction matrix, rows: symmetric positive definite, its scale the site's field.
    pub matrix: [[f64; 3]; 3],
    /// Calibrated field magnitude, input units: the site's F.
    pub field: f64,
    /// `accept` or `reject`.
    pub verdict: Verdict,
    /// Why, and what to do.
    pub reasons: Vec<String>,
    /// The heading error the parameters' uncertainty makes, degrees RMS over level
    /// attitudes and every heading.
    pub predicted_heading_error_deg: f64,
    /// The fit.
    pub attitude: AttitudeJson,
    /// The site the expected field is the World Magnetic Model's at.
    pub wmm: WmmJson,
}

/// The `attitude` object.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct AttitudeJson {
    /// `offsets`, `scale` or `soft_iron`.
    pub model: String,
    /// Why this path: `--attitude`, or `the log's attitude and site` (taken by itself;
    /// `--no-attitude` fits the sphere).
    #[serde(default)]
    pub chosen_by: String,
    /// The attitude's columns (W, X, Y, Z).
    pub attitude_columns: Vec<String>,
    /// Where the site came from: `--lat --lon`, or the log's positions (their mean).
    pub site_from: String,
    /// The standard rotation (ArduPilot's and PX4's number and name) nearest the readings'
    /// axes against the body's.
    pub rotation: RotationJson,
    /// The angle between the alignment found and that rotation, degrees.
    pub rotation_off_deg: f64,
    /// The rotation search, best first (three), each with its residual.
    pub candidates: Vec<RotationCandidateJson>,
    /// The alignment as a quaternion `w, x, y, z` (the readings' calibrated axes to the
    /// body's).
    pub alignment: [f64; 4],
    /// The motor term: input units per ampere of `column`, the readings' axes.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub motor: Option<MotorJson>,
    /// Every parameter fitted, with its standard error.
    pub parameters: Vec<ParameterJson>,
    /// The richer models' parameters the log leaves undetermined.
    pub undetermined: Vec<String>,
    /// Weighted RMS of the vector residual, a share of the field.
    pub residual_rms: f64,
    /// Share of 100 equal-area cells the expected field's direction reached in the body
    /// frame.
    pub coverage: f64,
    /// The largest angle of the expected field's direction from its mean, degrees.
    pub spread_deg: f64,
    /// The heading error the parameters' uncertainty makes, degrees RMS over level
    /// attitudes and every heading.
    pub heading_uncertainty_deg: f64,
    /// The heading the calibrated readings give against the expected field's at the
    /// vehicle's own attitudes, averaged per direction cell, RMS over the cells, degrees:
    /// what the model leaves.
    pub heading_residual_deg: f64,
}

/// A standard rotation.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct RotationJson {
    /// `COMPASS_ORIENT`, `CAL_MAGn_ROT`.
    pub number: u8,
    /// `ROTATION_` less the prefix.
    pub name: String,
}

/// One candidate of the rotation search.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct RotationCandidateJson {
    pub number: u8,
    pub name: String,
    /// The scale model's weighted residual with it, a share of the field.
    pub residual_rms: f64,
}

/// The motor term.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct MotorJson {
    /// The column of current (amperes).
    pub column: String,
    /// Input units per ampere, x, y, z (the readings' axes).
    pub per_ampere: [f64; 3],
    /// The column's range, amperes.
    pub range: [f64; 2],
}

/// One fitted parameter.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct ParameterJson {
    pub name: String,
    pub value: f64,
    pub standard_error: f64,
    pub determined: bool,
}

impl AttitudeReport {
    /// The rotation's matrix `Q` (the readings' axes to the body's).
    fn q(&self) -> magfit::nalgebra::Matrix3<f64> {
        magfit::heading::rotation::STANDARD
            .iter()
            .find(|s| s.number == self.attitude.rotation.number)
            .map_or(magfit::nalgebra::Matrix3::identity(), |s| s.matrix())
    }

    /// A [`FitReport`] of the parts every format shares, the offset and matrix turned by
    /// `q` (the identity: the readings' axes).
    fn as_fit_report(&self, q: &magfit::nalgebra::Matrix3<f64>) -> FitReport {
        use magfit::nalgebra::{Matrix3, Vector3};
        let p = Matrix3::from_fn(|i, j| self.matrix[i][j]);
        let turned = q * p * q.transpose();
        let offset = q * Vector3::from(self.offset);
        let mut report = FitReport::of_calibration(Parts {
            source: &self.source,
            columns: &self.columns,
            column_note: "the vehicle's attitude",
            samples: self.samples,
            model: "attitude",
            offset: [offset.x, offset.y, offset.z],
            matrix: [0, 1, 2].map(|i| [0, 1, 2].map(|j| turned[(i, j)])),
            field: self.field,
            residual_rms: self.attitude.residual_rms,
            coverage: self.attitude.coverage,
            verdict: self.verdict,
            reasons: &self.reasons,
        });
        report.refined = false;
        report.instance = self.instance;
        report.device_id = self.device_id;
        report
    }

    /// C header and Rust constants: the readings' axes (the motor term and the rotation in
    /// comments).
    pub fn c_header(&self) -> String {
        self.as_fit_report(&magfit::nalgebra::Matrix3::identity()).c_header()
    }

    pub fn rust_source(&self) -> String {
        self.as_fit_report(&magfit::nalgebra::Matrix3::identity()).rust_source()
    }

    /// ArduPilot: the orientation first (`COMPASS_ORIENT`, turning the readings into the
    /// body's axes), then in the body frame `OFS = −Q·b`, the matrix `Q·P·Qᵀ`, and the motor
    /// term `COMPASS_MOT = −Q·P·k` (mG per ampere, added after the matrix, with
    /// `COMPASS_MOTCT` 2: current), as `AP_Compass_Backend::correct_field` applies them.
    pub fn ardupilot_params(&self, gauss_per_unit: f64) -> String {
        use magfit::nalgebra::{Matrix3, Vector3};
        let q = self.q();
        let mut s = self.as_fit_report(&q).ardupilot_params(gauss_per_unit);
        let n = match self.instance.unwrap_or(0) {
            0 => String::new(),
            k => (k + 1).to_string(),
        };
        let r = &self.attitude.rotation;
        let _ = writeln!(
            s,
            "COMPASS_ORIENT{n},{}\n# ROTATION_{}: the readings' axes to the body's, as the log held them (an ArduPilot \
             log's MAG is already turned by the COMPASS_ORIENT in force: 0 keeps it; anything else combines with it); \
             {:.1}° of mounting beyond it is left to AHRS_TRIM",
            r.number, r.name, self.attitude.rotation_off_deg
        );
        if let Some(m) = &self.attitude.motor {
            let p = Matrix3::from_fn(|i, j| self.matrix[i][j]);
            let mot = -(q * p * Vector3::from(m.per_ampere)) * gauss_per_unit * 1000.0;
            for (k, axis) in ["X", "Y", "Z"].iter().enumerate() {
                let _ = writeln!(s, "COMPASS_MOT{n}_{axis},{}", pfloat(mot[k]));
            }
            let _ = writeln!(s, "COMPASS_MOTCT,2");
        }
        s
    }

    /// PX4: `CAL_MAGn_ROT` the rotation, offset and matrix in the readings' axes, and the
    /// power compensation `CAL_MAGn_{X,Y,Z}COMP = −1000·k` (gauss per kA, added to the
    /// reading before the offset, with `CAL_MAG_COMP_TYP` 2: current), as
    /// `calibration::Magnetometer::Correct` applies them.
    pub fn px4_params(&self, gauss_per_unit: f64) -> String {
        let n = self.instance.unwrap_or(0);
        let mut s = self.as_fit_report(&magfit::nalgebra::Matrix3::identity()).px4_params(gauss_per_unit);
        let r = &self.attitude.rotation;
        let _ = writeln!(
            s,
            "1\t1\tCAL_MAG{n}_ROT\t{}\t6\n# ROTATION_{}: the readings' axes (sensor_mag's) to the body's; {:.1}° of \
             mounting beyond it is left to SENS_BOARD_*_OFF",
            r.number, r.name, self.attitude.rotation_off_deg
        );
        if let Some(m) = &self.attitude.motor {
            for (k, axis) in ["X", "Y", "Z"].iter().enumerate() {
                let _ = writeln!(
                    s,
                    "1\t1\tCAL_MAG{n}_{axis}COMP\t{}\t9",
                    pfloat(-1000.0 * m.per_ampere[k] * gauss_per_unit)
                );
            }
            let _ = writeln!(s, "1\t1\tCAL_MAG_COMP_TYP\t2\t6");
        }
        s
    }

    /// ROS: the readings' axes.
    pub fn ros_params(&self, gauss_per_unit: f64) -> String {
        self.as_fit_report(&magfit::nalgebra::Matrix3::identity()).ros_params(gauss_per_unit)
    }

    /// The document, pretty-printed.
    pub fn json(&self) -> String {
        serde_json::to_string_pretty(self).expect("plain data serialises") + "\n"
    }

    /// For people.
    pub fn text(&self) -> String {
        let a = &self.attitude;
        let mut s = String::new();
        let _ = writeln!(
            s,
            "{}: {} samples with the vehicle's attitude, columns {}, attitude {}{}",
            self.source,
            self.samples,
            self.columns.join(", "),
            a.attitude_columns.join(", "),
            a.motor.as_ref().map_or(String::new(), |m| format!(", current {}", m.column))
        );
        let w = &self.wmm;
        let _ = writeln!(
            s,
            "site      WMM at {:.4}° {} {:.4}° {}, {:.0} m, {} ({}): F {:.0} nT, inclination {:.2}°, declination {:.2}°",
            w.latitude_deg.abs(),
            if w.latitude_deg >= 0.0 { "N" } else { "S" },
            w.longitude_deg.abs(),
            if w.longitude_deg >= 0.0 { "E" } else { "W" },
            w.altitude_m,
            w.date,
            a.site_from,
            w.field.field_nt,
            w.field.inclination_deg,
            w.field.declination_deg
        );
        s += &w.outside_models_line();
        let what = match a.model.as_str() {
            "offsets" => "offsets",
            "scale" => "offsets and a scale per axis",
            _ => "offsets and soft iron",
        };
        let _ = writeln!(
            s,
            "model     attitude-aided{}: {what}{}",
            match a.chosen_by.as_str() {
                "--attitude" | "" => String::new(),
                why => format!(" ({why}; --no-attitude fits the readings alone)"),
            },
            if a.motor.is_some() { ", and the field of the motor current" } else { "" }
        );
        let others: Vec<String> = a
            .candidates
            .iter()
            .skip(1)
            .take(2)
            .map(|c| format!("{} ({}) {}", c.name, c.number, pct(c.residual_rms)))
            .collect();
        let _ = writeln!(
            s,
            "rotation  {} ({}), {:.1}° off it{}",
            a.rotation.name,
            a.rotation.number,
            a.rotation_off_deg,
            match a.candidates.first() {
                Some(best) => format!(
                    " (the search, with a scale per axis: residual {}; next {})",
                    pct(best.residual_rms),
                    others.join(", ")
                ),
                None => String::new(),
            }
        );
        let _ = writeln!(s, "offset    {}", row(&self.offset));
        for (k, r) in self.matrix.iter().enumerate() {
            let _ = writeln!(s, "{}{}", if k == 0 { "matrix    " } else { "          " }, row(r));
        }
        if let Some(m) = &a.motor {
            let _ = writeln!(
                s,
                "motor     {} per ampere ({} {:.1}–{:.1} A)",
                row(&m.per_ampere),
                m.column,
                m.range[0],
                m.range[1]
            );
        }
        let _ = writeln!(s, "field     {} (the site's F)", num(self.field).trim_start());
        let _ = writeln!(
            s,
            "residual  {} of the field (each direction in the body frame weighted alike)",
            pct(a.residual_rms)
        );
        let _ = writeln!(
            s,
            "coverage  the field's direction in the body frame reached {:.0} % of the sphere, {:.0}° from its mean at most",
            a.coverage * 100.0,
            a.spread_deg
        );
        if !a.undetermined.is_empty() {
            // Grouped by model: "soft iron: offset x, matrix xz, …".
            let mut groups: Vec<(String, Vec<String>)> = Vec::new();
            for u in &a.undetermined {
                let (model, what) = u.split_once(": ").unwrap_or((u.as_str(), ""));
                let model = model.replace('_', " ");
                match groups.iter_mut().find(|(m, _)| *m == model) {
                    Some((_, w)) => w.push(what.to_string()),
                    None => groups.push((model, vec![what.to_string()])),
                }
            }
            for (k, (model, what)) in groups.iter().enumerate() {
                let _ = writeln!(
                    s,
                    "{}{model} model: {} undetermined ({})",
                    if k == 0 { "undetermined " } else { "             " },
                    what.len(),
                    what.join(", ")
                );
            }
        }
        let e = self.predicted_heading_error_deg;
        let _ = writeln!(
            s,
            "heading   {} RMS predicted (the parameters' uncertainty {:.2}° over level attitudes and every heading; \
             what the model leaves at the attitudes flown {:.2}°)",
            if e <= 90.0 { format!("{e:.2}°") } else { "more than 90°".into() },
            a.heading_uncertainty_deg,
            a.heading_residual_deg
        );
        let _ = writeln!(s, "verdict   {}", coloured_verdict(self.verdict));
        for r in &self.reasons {
            let _ = writeln!(s, "          {r}");
        }
        s
    }
}
