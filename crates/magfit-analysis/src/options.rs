//! What an analysis is asked: the options every front end gives (the command line's
//! flags, Python's keyword arguments, the page's controls), under the command line's
//! names in snake_case. With the `clap` feature they are the command line's flags too,
//! defined and documented here once.

use serde::{Deserialize, Serialize};
use std::path::PathBuf;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum Format {
    Text,
    Json,
    /// One line of JSON per input file (errors as `{"source", "error"}`), for many files.
    JsonLines,
}

/// `magfit fit` can also print the calibration as source code for a firmware.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum FitFormat {
    Text,
    Json,
    /// One line of JSON per input file (errors as `{"source", "error"}`), for many files.
    JsonLines,
    /// A C header: `static const float` offset and matrix.
    C,
    /// Rust constants.
    Rust,
    /// An ArduPilot parameter file (COMPASS_OFS_*, COMPASS_DIA_*, COMPASS_ODI_*, in
    /// milligauss; needs --units).
    Ardupilot,
    /// PX4 parameters in QGroundControl's file format (CAL_MAG0_*OFF, *SCALE, *ODIAG, in
    /// gauss; needs --units).
    Px4,
    /// ROS 2 parameters for the phidgets_spatial driver (cc_mag_field, cc_offset*,
    /// cc_gain*, cc_t*, in gauss; needs --units).
    Ros,
}

/// The units of the input.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum Units {
    /// Raw sensor counts (no fixed size: outputs that need a physical unit refuse them).
    #[cfg_attr(feature = "clap", value(name = "counts"))]
    #[serde(rename = "counts")]
    Counts,
    /// Microtesla.
    #[cfg_attr(feature = "clap", value(name = "uT"))]
    #[serde(rename = "uT")]
    Microtesla,
    /// Nanotesla.
    #[cfg_attr(feature = "clap", value(name = "nT"))]
    #[serde(rename = "nT")]
    Nanotesla,
    /// Tesla.
    #[cfg_attr(feature = "clap", value(name = "T"))]
    #[serde(rename = "T")]
    Tesla,
    /// Gauss.
    #[cfg_attr(feature = "clap", value(name = "gauss"))]
    #[serde(rename = "gauss")]
    Gauss,
    /// Milligauss.
    #[cfg_attr(feature = "clap", value(name = "mG"))]
    #[serde(rename = "mG")]
    Milligauss,
}

/// What the numbers mean: the input's units and the field's inclination where it was
/// recorded (for `fit`, `judge` and `report`).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
#[serde(default)]
pub struct FieldFlags {
    /// The input's units: counts, uT, nT, T, gauss or mG. Needed for --format ardupilot,
    /// px4 and ros (their firmware expects milligauss or gauss); with it the field is
    /// checked against the Earth's 22–67 µT, without it magfit says what the field looks
    /// like.
    #[cfg_attr(feature = "clap", arg(long, value_enum))]
    pub units: Option<Units>,
    /// The field's inclination where the data were recorded, degrees (−90 to 90; about
    /// 60 in central Europe, 65 in Canada, −50 in southern Australia): the error is then
    /// also given in degrees of heading there, not only as the least it can be.
    #[cfg_attr(feature = "clap", arg(long, value_name = "DEG", allow_hyphen_values = true))]
    pub inclination: Option<f64>,
    #[cfg_attr(feature = "clap", command(flatten))]
    #[serde(flatten)]
    pub site: SiteFlags,
}

/// Where and when the data were recorded: the World Magnetic Model's field there.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
#[serde(default)]
pub struct SiteFlags {
    /// Where the data were recorded, degrees north (with --lon): the site's field from the
    /// World Magnetic Model is shown and the fitted field compared with it; its
    /// inclination is taken unless --inclination is given, its declination gives `apply`'s
    /// true heading.
    #[cfg_attr(
        feature = "clap",
        arg(long, value_name = "DEG", allow_hyphen_values = true, requires = "lon")
    )]
    pub lat: Option<f64>,
    /// Where the data were recorded, degrees east (with --lat).
    #[cfg_attr(
        feature = "clap",
        arg(long, value_name = "DEG", allow_hyphen_values = true, requires = "lat")
    )]
    pub lon: Option<f64>,
    /// Height above the WGS 84 ellipsoid, metres (with --lat, --lon). Default: 0.
    #[cfg_attr(feature = "clap", arg(long, value_name = "M", allow_hyphen_values = true, requires = "lat"))]
    pub alt: Option<f64>,
    /// When the data were recorded, YYYY-MM-DD (with --lat, --lon). Default: today.
    #[cfg_attr(feature = "clap", arg(long, value_name = "YYYY-MM-DD", requires = "lat"))]
    pub date: Option<String>,
}

/// The accelerometer beside the magnetometer (for `fit`, `judge`, `apply`).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
#[serde(default)]
pub struct AccelFlags {
    /// The accelerometer's x, y, z columns (names or 1-based indices). Without it, columns
    /// named like an accelerometer's (ax, acc_x, accel_x, AccX, Accelerometer X, …) are
    /// taken: the still samples give the magnetometer's rotation against it and the dip.
    #[cfg_attr(feature = "clap", arg(long, value_name = "A,B,C"))]
    pub acc_columns: Option<String>,
    /// Which way the accelerometer's reading at rest points: up (specific force, what an
    /// accelerometer measures) or down (software that reports gravity, as iOS Core Motion
    /// does). Default: up, or what the calibration says (`apply`).
    #[cfg_attr(feature = "clap", arg(long, value_enum))]
    pub accel_reads: Option<AccelReads>,
    /// The accelerometer's own calibration (`magfit fit --sensor accel -o FILE`): its
    /// readings are calibrated before they give the tilt. `fit` keeps it in its document,
    /// for `apply`.
    #[cfg_attr(feature = "clap", arg(long, value_name = "FILE"))]
    pub acc_calibration: Option<PathBuf>,
}

/// Which sensor `--sensor` calibrates.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum Sensor {
    Mag,
    Accel,
}

/// Which way an accelerometer's reading at rest points.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum AccelReads {
    Up,
    Down,
}

/// The attitude-aided fit's models (`--attitude-model`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum AttitudeModelArg {
    /// Offsets (and the motor term), the scale taken as right.
    Offsets,
    /// Offsets and a scale per axis.
    Scale,
    /// Offsets and the full matrix.
    SoftIron,
}

/// A gyroscope beside the magnetometer, for a calibration that needs no sphere and that
/// rests or a field that differs from place to place do not pull.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
#[serde(default)]
pub struct GyroFlags {
    /// Calibrate with the gyroscope in these columns (X,Y,Z, the magnetometer's frame or
    /// any fixed rotation of it): the calibrated field must turn as the gyroscope says.
    /// Needs a time column; the readings' lag and the gyroscope's bias are found.
    #[cfg_attr(feature = "clap", arg(long, value_name = "X,Y,Z"))]
    pub gyro: Option<String>,
    /// With --gyro: the gyroscope's units.
    #[cfg_attr(feature = "clap", arg(long, value_name = "UNITS", requires = "gyro", default_value = "rad/s", value_parser = ["rad/s", "deg/s"]))]
    pub gyro_units: String,
}

/// A reference orientation per row, for a calibration that needs no sphere.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
#[serde(default)]
pub struct ReferenceFlags {
    /// Calibrate against a reference orientation in these columns: a unit quaternion
    /// W,X,Y,Z turning the sensor's frame into the world's (motion capture, a turntable, a
    /// trusted AHRS). Needs a time column; empty cells are rows without a reference.
    #[cfg_attr(feature = "clap", arg(long, value_name = "W,X,Y,Z"))]
    pub orientation: Option<String>,
    /// With --orientation: the sensor's position X,Y,Z in metres, to fit the field's
    /// gradient as well (a lab's field is not uniform).
    #[cfg_attr(feature = "clap", arg(long, value_name = "X,Y,Z", requires = "orientation"))]
    pub position: Option<String>,
    /// With --orientation: the readings' lag behind the reference, milliseconds (default:
    /// found, within −10 to 50 ms).
    #[cfg_attr(
        feature = "clap",
        arg(long, value_name = "MS", requires = "orientation", allow_hyphen_values = true)
    )]
    pub lag: Option<f64>,
    /// With --orientation: use only the rows where this column is not 0 (a movement flag).
    #[cfg_attr(feature = "clap", arg(long, value_name = "COLUMN", requires = "orientation"))]
    pub rows_where: Option<String>,
}

/// The field strength the data should have, when it is known.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
#[serde(default)]
pub struct KnownField {
    /// Known field strength in input units: the matrix is scaled so that |calibrated|
    /// equals it, and the judgement's indices are normalised by it (else by the fit's).
    #[cfg_attr(feature = "clap", arg(long, value_name = "F", value_parser = positive_field))]
    pub field: Option<f64>,
}

/// `--window`: judge the recording's consecutive windows too.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
#[serde(default)]
pub struct WindowFlag {
    /// Also judge consecutive windows of N samples (as the paper's groups of 200), each
    /// fitted on its own from the samples the whole's fit kept.
    #[cfg_attr(feature = "clap", arg(long, value_name = "N", value_parser = window_size))]
    pub window: Option<usize>,
}

/// What the judgement needs besides the input.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
#[serde(default)]
pub struct JudgeFlags {
    /// The full-sphere vector error ε you accept (0.01 = 1 %, about 0.6° of heading).
    #[cfg_attr(feature = "clap", arg(long, value_name = "E", default_value_t = 0.01, value_parser = vector_error_limit))]
    pub max_error: f64,
    /// Normalise the paper's indices by its own constants (648, 555, 3.28e6) instead of
    /// the field radius.
    #[cfg_attr(feature = "clap", arg(long))]
    pub paper_constants: bool,
    /// Fit every sample: do not leave out glitches, spikes and disturbed stretches.
    #[cfg_attr(feature = "clap", arg(long))]
    pub keep_outliers: bool,
}

impl Units {
    /// Every unit, in the order `--units` lists them.
    pub const ALL: [Units; 6] =
        [Units::Counts, Units::Microtesla, Units::Nanotesla, Units::Tesla, Units::Gauss, Units::Milligauss];

    /// The unit `--units` names so (exactly, case and all).
    pub fn from_name(name: &str) -> Option<Units> {
        Units::ALL.into_iter().find(|u| u.name() == name)
    }

    /// Gauss per input unit (`None` for counts).
    pub fn gauss(self) -> Option<f64> {
        match self {
            Units::Counts => None,
            Units::Microtesla => Some(0.01),
            Units::Nanotesla => Some(1e-5),
            Units::Tesla => Some(1e4),
            Units::Gauss => Some(1.0),
            Units::Milligauss => Some(1e-3),
        }
    }

    /// The name `--units` takes.
    pub fn name(self) -> &'static str {
        match self {
            Units::Counts => "counts",
            Units::Microtesla => "uT",
            Units::Nanotesla => "nT",
            Units::Tesla => "T",
            Units::Gauss => "gauss",
            Units::Milligauss => "mG",
        }
    }
}

impl AttitudeModelArg {
    pub fn model(self) -> magfit::fit::attitude::AttitudeModel {
        use magfit::fit::attitude::AttitudeModel;
        match self {
            AttitudeModelArg::Offsets => AttitudeModel::Offsets,
            AttitudeModelArg::Scale => AttitudeModel::Scale,
            AttitudeModelArg::SoftIron => AttitudeModel::SoftIron,
        }
    }
}

impl JudgeFlags {
    /// The judgement's options, with the known field when there is one.
    pub fn options(&self, known: KnownField) -> magfit::judge::JudgeOptions {
        magfit::judge::JudgeOptions {
            field: known.field,
            max_error: self.max_error,
            paper_constants: self.paper_constants,
        }
    }

    /// The pipeline's options: the judgement's, robust unless --keep-outliers, and the
    /// windows asked for.
    pub fn pipeline(&self, known: KnownField, window: Option<usize>) -> magfit::Options {
        magfit::Options {
            judge: self.options(known),
            robust: !self.keep_outliers,
            window,
            ..magfit::Options::default()
        }
    }
}

/// The models `--model` takes, by the names the core gives them.
/// The models' names, as `--model` takes them.
#[cfg(feature = "clap")]
pub fn model_parser() -> impl clap::builder::TypedValueParser<Value = magfit::Model> {
    use clap::builder::TypedValueParser;
    clap::builder::PossibleValuesParser::new(magfit::Model::ALL.map(magfit::Model::name))
        .map(|name| name.parse::<magfit::Model>().expect("one of the models' names"))
}

/// A known field strength: positive and finite.
/// A field strength: a positive number.
pub fn positive_field(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(f) if f.is_finite() && f > 0.0 => Ok(f),
        Ok(f) => Err(format!("must be a positive number, got {f}")),
        Err(_) => Err(format!("not a number: {s:?}")),
    }
}

/// A full-sphere vector error ε, as a fraction: 0.01 is 1 %.
/// A limit of the vector error: a fraction, 0.01 = 1 %.
pub fn vector_error_limit(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(e) if !(e.is_finite() && e > 0.0) => Err(format!("must be a positive number, got {e}")),
        Ok(e) if e >= 1.0 => {
            Err(format!("is a fraction (0.01 = 1 %), got {e} = {} %: did you mean {}?", e * 100.0, e / 100.0))
        }
        Ok(e) => Ok(e),
        Err(_) => Err(format!("not a number: {s:?}")),
    }
}

/// A window of at least one sample.
/// A window: a whole number of samples, at least 1.
pub fn window_size(s: &str) -> Result<usize, String> {
    match s.trim().parse::<usize>() {
        Ok(0) => Err("must be at least 1".into()),
        Ok(n) => Ok(n),
        Err(_) => Err(format!("not a whole number of samples: {s:?}")),
    }
}

impl Default for GyroFlags {
    fn default() -> Self {
        GyroFlags { gyro: None, gyro_units: "rad/s".into() }
    }
}

impl Default for JudgeFlags {
    fn default() -> Self {
        JudgeFlags { max_error: 0.01, paper_constants: false, keep_outliers: false }
    }
}

/// How to read a recording's magnetometer: its columns, bad lines, which of several.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
#[serde(default)]
pub struct InputFlags {
    /// The x, y, z columns, by header name or 1-based index, e.g. mx,my,mz or 2,3,4.
    /// Default: columns named x/y/z, mx/my/mz, magx/magy/magz, …, else the first three numeric.
    #[cfg_attr(feature = "clap", arg(long, value_name = "A,B,C"))]
    pub columns: Option<String>,
    /// Skip data lines that cannot be read (counted and reported) instead of stopping.
    #[cfg_attr(feature = "clap", arg(long))]
    pub skip_bad_lines: bool,
    /// Of a file with several magnetometers (mag0_x…, mag1_x… columns, an instance column
    /// I, a log's instances or topics), the one numbered N. Default: `fit` and `judge` take
    /// each; others ask for one.
    #[cfg_attr(feature = "clap", arg(long, value_name = "N"))]
    pub instance: Option<usize>,
}

/// Everything `magfit fit`, `judge` and `report` are asked besides the file and the
/// output: the options of [`crate::fit()`], [`crate::judge()`] and [`crate::report`], named
/// as the flags are (`--heading-column` is `heading_column`).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(default)]
pub struct Options {
    #[serde(flatten)]
    pub input: InputFlags,
    /// The calibration model.
    pub model: magfit::Model,
    /// Keep the closed-form fit.
    pub no_refine: bool,
    /// Leave the noise's bias in (the Li–Griffiths closed form and the plain geometric
    /// optimum, as other tools fit).
    pub no_noise_correction: bool,
    #[serde(flatten)]
    pub known: KnownField,
    #[serde(flatten)]
    pub field_flags: FieldFlags,
    #[serde(flatten)]
    pub judge: JudgeFlags,
    #[serde(flatten)]
    pub reference: ReferenceFlags,
    #[serde(flatten)]
    pub gyro: GyroFlags,
    #[serde(flatten)]
    pub accel: AccelFlags,
    /// Reject above this heading error, degrees.
    pub max_heading_error: Option<f64>,
    /// A vehicle's level turns.
    pub vehicle: bool,
    /// A column of known headings for the deviation curve.
    pub heading_column: Option<String>,
    /// That column is from true north.
    pub heading_true: bool,
    /// The compass's mounting on the vehicle, in ArduPilot's rotation names (`COMPASS_ORIENT`:
    /// `ROLL_180`, `YAW_90`, … or their numbers): which way is down on the level-turn path
    /// and which axis is forward in its headings.
    pub mount: Option<String>,
    /// The attitude-aided calibration.
    pub attitude: bool,
    /// Not the attitude-aided calibration, even for a log that holds the attitude and the site.
    pub no_attitude: bool,
    /// Its model.
    pub attitude_model: Option<AttitudeModelArg>,
    /// Which sensor to calibrate.
    pub sensor: Sensor,
    /// Judge windows of this many samples too (`judge`, `report`).
    pub window: Option<usize>,
    /// A simulated truth to compare the calibration with (`fit`'s text says ε).
    #[serde(skip)]
    pub truth: Option<crate::truth::Truth>,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            input: InputFlags::default(),
            model: magfit::Model::Ellipsoid,
            no_refine: false,
            no_noise_correction: false,
            known: KnownField::default(),
            field_flags: FieldFlags::default(),
            judge: JudgeFlags::default(),
            reference: ReferenceFlags::default(),
            gyro: GyroFlags::default(),
            accel: AccelFlags::default(),
            max_heading_error: None,
            vehicle: false,
            heading_column: None,
            heading_true: false,
            mount: None,
            attitude: false,
            no_attitude: false,
            attitude_model: None,
            sensor: Sensor::Mag,
            window: None,
            truth: None,
        }
    }
}

/// The standard rotation `--mount` names; an error naming the flag for any other.
pub fn mount(
    name: Option<&str>,
) -> Result<Option<&'static magfit::heading::rotation::StandardRotation>, crate::Error> {
    name.map(|n| {
        magfit::heading::rotation::named(n).ok_or_else(|| {
            crate::Error::input(
                "--mount",
                None,
                format!("no rotation {n:?}: ArduPilot's names, as COMPASS_ORIENT takes them (NONE, YAW_90, ROLL_180, ROLL_180_YAW_90, …), or their numbers 0–40"),
            )
        })
    })
    .transpose()
}
