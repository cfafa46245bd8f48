//! Every flag of every subcommand, defined and documented once.

use clap::{Args, Parser, Subcommand, ValueEnum};
pub use magfit_analysis::options::*;
use std::path::PathBuf;

const EXIT_CODES: &str = "Exit codes: 0 success (for judge: the verdict is accept); 1 judge: the verdict is reject;\n2 bad input, a fit that cannot be made, or bad arguments.";

#[derive(Parser, Debug)]
#[command(name = "magfit", version, about = "Calibrate three-axis magnetometers, and know when the data is good enough", after_help = EXIT_CODES)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Fit a calibration (offset, matrix, field) to raw samples.
    #[command(after_help = concat!(
        "Examples:\n  magfit fit tests/data/real/hamagure_set1/data-set_1.csv --format json -o cal.json\n  magfit fit tests/data/real/hamagure_set1/data-set_1.csv --format c > mag_calibration.h\n\n",
        "calibrated = matrix · (raw − offset); matrix symmetric positive definite, determinant 1 unless --field is given.\n\n",
        "Exit codes: 0 success; 2 bad input, a fit that cannot be made, or bad arguments."
    ))]
    Fit(FitArgs),
    /// Apply a calibration to raw samples: the other columns as read, then x,y,z,magnitude.
    #[command(after_help = concat!(
        "Example:\n  magfit apply --calibration cal.json tests/data/real/hamagure_set1/data-set_1.csv > calibrated.csv\n\n",
        "Exit codes: 0 success; 2 bad input, a fit that cannot be made, or bad arguments."
    ))]
    Apply(ApplyArgs),
    /// Judge whether the data are good enough to calibrate from, and where to rotate next.
    #[command(after_help = concat!(
        "Example:\n  magfit judge tests/data/real/hamagure_set2/data-set_2.csv --window 1000\n\n",
        "Exit codes: 0 the overall verdict is accept; 1 it is reject; 2 bad input or bad arguments."
    ))]
    Judge(JudgeArgs),
    /// Calibrate from a stream of lines as the sensor turns: a screen of the coverage, the
    /// verdict and where to turn on a terminal (keys q quit and save, s save, r reset, p
    /// pause), else one JSON line per refit.
    #[command(after_help = concat!(
        "Examples:\n  magfit live --port /dev/ttyACM0 --auto-stop -o cal.json\n  ssh board cat /dev/ttyACM0 | magfit live -\n  magfit live --follow log.csv --format json-lines\n\n",
        "Lines: MotionCal's Raw: (counts of 0.1 µT) and Uni: (µT), plain x,y,z (or t,x,y,z: the reading last),\n",
        "or CSV under a header naming the magnetometer's columns. Other lines are counted, never fatal.\n\n",
        "Exit codes: 0 the last verdict is accept; 1 it is reject; 2 bad input, bad arguments, or a port that\n",
        "went away (the recording and the last calibration are kept)."
    ))]
    Live(LiveArgs),
    /// Rerun the paper's experiment (section 4) on simulated data with a known truth.
    #[command(after_help = concat!(
        "Example:\n  magfit experiment --seed 1 -o experiment/\n\n",
        "Writes experiment.json, experiment.csv and fig5.svg to -o (also spelled --out).\n\n",
        "Exit codes: 0 success; 2 bad arguments or an unwritable directory."
    ))]
    Experiment(ExperimentArgs),
    /// Measure how well each judge predicts the actual error, on simulated or real windows.
    #[command(after_help = concat!(
        "Examples:\n  magfit evaluate --windows 2000 --seed 2 --oracle 32\n  magfit evaluate --real tests/data/real\n  magfit evaluate --stream --seeds 40\n\n",
        "Exit codes: 0 success; 2 bad arguments."
    ))]
    Evaluate(EvaluateArgs),
    /// Tune the paper's fuzzy system on simulated windows; prints the constants for
    /// crates/magfit/src/judge/rules.rs.
    #[command(name = "tune-fuzzy", after_help = concat!(
        "Example:\n  magfit tune-fuzzy --windows 3000 --seed 1\n\n",
        "Exit codes: 0 success; 2 bad arguments."
    ))]
    TuneFuzzy(TuneArgs),
    /// Write a self-contained HTML report: verdict, calibration, plots of the data.
    #[command(after_help = concat!(
        "Example:\n  magfit report tests/data/real/hamagure_set2/data-set_2.csv --window 2000 -o report.html\n\n",
        "The report needs no network: styles and SVG plots are inside the file. --svg DIR also writes\n",
        "each plot as its own SVG file.\n\n",
        "Exit codes: 0 the report was written (whatever the verdict); 2 bad input or bad arguments."
    ))]
    Report(ReportArgs),
    /// Leave out glitches, spikes and disturbed stretches: write the inliers (or every row, flagged).
    #[command(after_help = concat!(
        "Examples:\n  magfit clean tests/data/real/broad_30_stationary_magnet_C/mag.csv -o cleaned.csv\n",
        "  magfit clean tests/data/real/hamagure_set1/data-set_1.csv --flag\n\n",
        "Rows are written as read (every column). What was found goes to standard error.\n\n",
        "Exit codes: 0 success; 2 bad input, a fit that cannot be made, or bad arguments."
    ))]
    Clean(CleanArgs),
    /// Simulate raw samples of the paper's error model (eq. 1).
    #[command(after_help = concat!(
        "Example:\n  magfit simulate --coverage cap:60 --random-distortion --seed 3 --truth truth.json > cap.csv\n\n",
        "Coverage patterns: full (uniform), walk (a hand turning the sensor), cap:DEG (within DEG of +z),\n",
        "band:DEG (within ±DEG/2 of the xy plane), circles:K (rotations about K axes), plane (yaw only).\n\n",
        "Exit codes: 0 success; 2 bad arguments."
    ))]
    Simulate(SimulateArgs),
    /// The fixed-yaw quick calibration: a few seconds of a still vehicle at a known yaw,
    /// its tilt from the accelerometer and the site's field give the offsets.
    #[command(after_help = concat!(
        "Example:\n  magfit quick still.csv --yaw 90 --lat 52.51 --lon 13.33 --units uT -o cal.json\n\n",
        "It assumes the field is nearly spherical and its scale right (the matrix is the identity); docs/vehicle.md.\n\n",
        "Exit codes: 0 success; 2 bad input (the sensor moved, no accelerometer, units unknown) or bad arguments."
    ))]
    Quick(QuickArgs),
}

/// `magfit quick`.
#[derive(Args, Debug, Clone)]
pub struct QuickArgs {
    #[command(flatten)]
    pub input: InputArgs,
    /// The true heading of the sensor's +x axis, degrees clockwise from true north (the
    /// site's declination turns it to magnetic).
    #[arg(long, value_name = "DEG", allow_hyphen_values = true)]
    pub yaw: f64,
    /// How well the yaw is known, degrees (1σ).
    #[arg(long, value_name = "DEG", default_value_t = 2.0)]
    pub yaw_sd: f64,
    /// The input's units (the site's field is in nT): uT, nT, T, gauss, mG.
    #[arg(long, value_enum)]
    pub units: Option<Units>,
    #[command(flatten)]
    pub site: SiteFlags,
    #[command(flatten)]
    pub accel: AccelFlags,
    /// text or json.
    #[arg(long, value_enum, default_value_t = Format::Text)]
    pub format: Format,
    /// Write the calibration (JSON, which apply reads) here.
    #[arg(short, long, value_name = "FILE")]
    pub output: Option<PathBuf>,
}

/// The input file and how to read its columns.
#[derive(Args, Debug, Clone)]
pub struct InputArgs {
    /// Input file (CSV, TSV, semicolon or space separated; or a flight log: PX4 .ulg,
    /// ArduPilot .bin, ROS .bag or .mcap), or - for standard input.
    pub file: String,
    #[command(flatten)]
    pub flags: InputFlags,
}

#[derive(Args, Debug, Clone)]
pub struct FitArgs {
    #[command(flatten)]
    pub input: InputArgs,
    /// More input files, each fitted on its own, on all cores: --format text, json or
    /// json-lines; a file that cannot be read is reported and the rest go on.
    #[arg(value_name = "MORE")]
    pub more: Vec<String>,
    /// Calibration model: sphere (4 parameters), axis (6, the paper's eq. 4),
    /// ellipsoid (9, Li–Griffiths), auto (chosen by information criterion).
    #[arg(long, default_value = "ellipsoid", value_parser = model_parser())]
    pub model: magfit::Model,
    /// Keep the closed-form fit; skip the geometric (maximum-likelihood) refinement.
    #[arg(long)]
    pub no_refine: bool,
    /// Leave the noise's bias in: the Li–Griffiths closed form and the plain
    /// maximum-likelihood optimum, as other tools fit (docs/noise.md).
    #[arg(long)]
    pub no_noise_correction: bool,
    #[command(flatten)]
    pub known: KnownField,
    /// Output format: text, json, or c / rust source for a firmware. Without it: text on
    /// standard output, and for -o the format its extension says (.json, .h/.c, .rs; JSON
    /// otherwise).
    #[arg(long, value_enum)]
    pub format: Option<FitFormat>,
    /// Write the result here in the chosen format (JSON is what `magfit apply` reads); the
    /// text summary still goes to standard output.
    #[arg(short, long, value_name = "FILE")]
    pub output: Option<PathBuf>,
    #[command(flatten)]
    pub field_flags: FieldFlags,
    /// A simulated truth (`magfit simulate --truth`): also print the fit's full-sphere error
    /// ε against it, and in degrees of heading.
    #[arg(long, value_name = "FILE")]
    pub truth: Option<PathBuf>,
    #[command(flatten)]
    pub judge: JudgeFlags,
    #[command(flatten)]
    pub reference: ReferenceFlags,
    #[command(flatten)]
    pub gyro: GyroFlags,
    #[command(flatten)]
    pub accel: AccelFlags,
    /// Reject when the heading error predicted from the calibration and the alignment
    /// (with an accelerometer) is more than this many degrees.
    #[arg(long, value_name = "DEG")]
    pub max_heading_error: Option<f64>,
    /// A vehicle that turns level and cannot tumble: calibrate from level turns
    /// (docs/vehicle.md). Chosen by itself when the samples lie on one plane.
    #[arg(long)]
    pub vehicle: bool,
    /// A column of known headings (GPS course, a swing's marked headings), degrees from
    /// magnetic north: the compass's deviation curve against it, on the level-turn path.
    #[arg(long, value_name = "NAME")]
    pub heading_column: Option<String>,
    /// The --heading-column is from true north (a GPS course): the site's declination
    /// (--lat --lon) turns it to magnetic.
    #[arg(long, requires = "heading_column")]
    pub heading_true: bool,
    /// The compass's mounting on the vehicle, as COMPASS_ORIENT names it (NONE, YAW_90,
    /// ROLL_180, …, or 0–40): which way is down for level turns without an accelerometer,
    /// and which axis is forward in their headings; written into the calibration.
    #[arg(long, value_name = "ROTATION")]
    pub mount: Option<String>,
    #[command(flatten)]
    pub attitude: AttitudeFlags,
    /// Which sensor to calibrate: mag (the magnetometer's columns), or accel (the
    /// accelerometer's still samples, on a sphere of 1 g: 6 or more still poses).
    #[arg(long, value_enum, default_value_t = Sensor::Mag)]
    pub sensor: Sensor,
}

/// The attitude-aided path's flags, for fit and judge alike.
#[derive(Args, Debug, Clone, Copy)]
pub struct AttitudeFlags {
    /// Calibrate against the vehicle's own attitude (columns q_w, q_x, q_y, q_z: body
    /// forward-right-down to north-east-down, as a PX4 or ArduPilot log's are read) and the
    /// World Magnetic Model's field at the site (docs/attitude.md).
    /// A log that holds the attitude and the site (its positions or --lat --lon) is
    /// calibrated so by itself.
    #[arg(long, conflicts_with = "no_attitude")]
    pub attitude: bool,
    /// Use the readings alone (the sphere) even when the log holds the attitude and the site.
    #[arg(long)]
    pub no_attitude: bool,
    /// With the attitude: the model (default: the one with the least heading error
    /// predicted among those the log determines).
    #[arg(long, value_enum, conflicts_with = "no_attitude")]
    pub attitude_model: Option<AttitudeModelArg>,
}

#[derive(Args, Debug)]
pub struct JudgeArgs {
    #[command(flatten)]
    pub input: InputArgs,
    /// More input files, each judged on its own, on all cores (--format json-lines gives a
    /// line per file); a file that cannot be read is reported and the rest go on.
    #[arg(value_name = "MORE")]
    pub more: Vec<String>,
    #[command(flatten)]
    pub window: WindowFlag,
    #[command(flatten)]
    pub known: KnownField,
    #[command(flatten)]
    pub field_flags: FieldFlags,
    #[command(flatten)]
    pub judge: JudgeFlags,
    #[command(flatten)]
    pub gyro: GyroFlags,
    #[command(flatten)]
    pub accel: AccelFlags,
    /// Reject when the heading error predicted from the calibration and the alignment
    /// (with an accelerometer) is more than this many degrees.
    #[arg(long, value_name = "DEG")]
    pub max_heading_error: Option<f64>,
    #[command(flatten)]
    pub attitude: AttitudeFlags,
    /// A vehicle that turns level and cannot tumble: calibrate from level turns
    /// (docs/vehicle.md). Chosen by itself when the samples lie on one plane.
    #[arg(long)]
    pub vehicle: bool,
    /// A column of known headings (GPS course, a swing's marked headings), degrees from
    /// magnetic north: the compass's deviation curve against it, on the level-turn path.
    #[arg(long, value_name = "NAME")]
    pub heading_column: Option<String>,
    /// The --heading-column is from true north (a GPS course): the site's declination
    /// (--lat --lon) turns it to magnetic.
    #[arg(long, requires = "heading_column")]
    pub heading_true: bool,
    /// The compass's mounting on the vehicle, as COMPASS_ORIENT names it (NONE, YAW_90,
    /// ROLL_180, …, or 0–40): which way is down for level turns without an accelerometer,
    /// and which axis is forward in their headings; written into the calibration.
    #[arg(long, value_name = "ROTATION")]
    pub mount: Option<String>,
    /// Which sensor to calibrate: mag (the magnetometer's columns), or accel (the
    /// accelerometer's still samples, on a sphere of 1 g: 6 or more still poses).
    #[arg(long, value_enum, default_value_t = Sensor::Mag)]
    pub sensor: Sensor,
    /// Leave the noise's bias in, as `fit --no-noise-correction` does (docs/noise.md).
    #[arg(long)]
    pub no_noise_correction: bool,
    /// Output format on standard output.
    #[arg(long, value_enum, default_value_t = Format::Text)]
    pub format: Format,
}

#[derive(Args, Debug)]
pub struct EvaluateArgs {
    /// Number of simulated windows.
    #[arg(long, default_value_t = 2000)]
    pub windows: usize,
    /// Random seed (the fuzzy system was tuned on seed 1: evaluate on another).
    #[arg(long, default_value_t = 2)]
    pub seed: u64,
    /// A window is bad when the actual ε of magfit's fit exceeds this.
    #[arg(long, value_name = "E", default_value_t = 0.01, value_parser = vector_error_limit)]
    pub max_error: f64,
    /// Also score the oracle, P(ε > limit) from this many re-simulations of each window
    /// with its true distortion: the ceiling any judge can reach (0 to skip).
    #[arg(long, value_name = "R", default_value_t = 0)]
    pub oracle: usize,
    /// Simulated recordings per fault kind for the robustness table (0 to skip).
    #[arg(long, value_name = "N", default_value_t = 10)]
    pub robustness: usize,
    /// The simulated windows' residuals: white noise, realistic (correlated noise, a
    /// non-ellipsoidal distortion, drift, quantisation) or mixed (every other window).
    #[arg(long, value_enum, default_value_t = ResidualsArg::White)]
    pub residuals: ResidualsArg,
    /// Evaluate on real recordings instead: windows carved from each full-coverage,
    /// accepted recording in DIR (one per subdirectory, or the files in DIR), the whole
    /// recording's robust fit as the truth.
    #[arg(long, value_name = "DIR")]
    pub real: Option<PathBuf>,
    /// Windows carved from each real recording (with --real).
    #[arg(long, value_name = "N", default_value_t = 160)]
    pub per_recording: usize,
    /// Evaluate against an independent truth instead: each recording in DIR with a
    /// reference orientation (columns quat_w..quat_z, pos_x_m..pos_z_m, movement, as
    /// BROAD's converter writes them) scored against its own orientation-aided calibration:
    /// the whole file, its movement phase, and windows of it.
    #[arg(long, value_name = "DIR", conflicts_with = "real")]
    pub reference: Option<PathBuf>,
    /// Window sizes (with --reference), in samples of the movement rows that --thin keeps.
    #[arg(long, value_name = "N,N,…", default_value = "200,400,1000", value_delimiter = ',')]
    pub sizes: Vec<usize>,
    /// With --reference: the heading against the reference's, per recording, raw,
    /// calibrated, aligned and with the truth's calibration, at the still samples.
    #[arg(long, requires = "reference")]
    pub heading: bool,
    /// Use every this many rows for the windows (with --reference): 5 turns BROAD's
    /// 285.7 Hz into 57 Hz.
    #[arg(long, value_name = "K", default_value_t = 5)]
    pub thin: usize,
    /// Evaluate live stopping instead: simulated hand-held streams through `magfit live`'s
    /// stopping rule, its first accept and MotionCal's rule, side by side.
    #[arg(long)]
    pub stream: bool,
    /// Seeds per coverage (with --stream).
    #[arg(long, value_name = "N", default_value_t = 5)]
    pub seeds: u64,
    /// The stopping rule to measure (with --stream): consecutive accepting refits.
    #[arg(long, value_name = "K", default_value_t = magfit::stream::SETTLE_REFITS)]
    pub settle_refits: usize,
    /// The stopping rule to measure (with --stream): the prediction's share of the limit.
    #[arg(long, value_name = "F", default_value_t = magfit::stream::SETTLE_MARGIN)]
    pub settle_margin: f64,
    /// Samples the stream keeps (with --stream; default: a microcontroller's 600;
    /// `magfit live` keeps 30 000).
    #[arg(long, value_name = "N", default_value_t = magfit::stream::CAPACITY)]
    pub capacity: usize,
    /// The streams' noise σ (with --stream), counts of the 500-count field: 10 is 1 µT of
    /// 50 µT.
    #[arg(long, value_name = "COUNTS", default_value_t = magfit_lab::stopping::STREAM_NOISE)]
    pub noise: f64,
    /// The first seed (with --stream; seeds run from it).
    #[arg(long, value_name = "S", default_value_t = 0)]
    pub first_seed: u64,
    /// Refit every this many samples (with --stream).
    #[arg(long, value_name = "K", default_value_t = magfit::stream::REFIT_EVERY)]
    pub refit_every: usize,
    /// Output format on standard output.
    #[arg(long, value_enum, default_value_t = Format::Text)]
    pub format: Format,
}

/// `evaluate --residuals`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ResidualsArg {
    White,
    Realistic,
    Mixed,
}

#[derive(Args, Debug)]
pub struct ExperimentArgs {
    /// Random seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Directory for experiment.json, experiment.csv and fig5.svg (created if missing).
    #[arg(short, long = "output", visible_alias = "out", value_name = "DIR", default_value = ".")]
    pub out: PathBuf,
    #[command(flatten)]
    pub judge: JudgeFlags,
}

#[derive(Args, Debug)]
pub struct TuneArgs {
    /// Number of simulated windows.
    #[arg(long, default_value_t = 3000)]
    pub windows: usize,
    /// Random seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

#[derive(Args, Debug)]
pub struct ReportArgs {
    #[command(flatten)]
    pub input: InputArgs,
    /// Where to write the HTML report.
    #[arg(short, long, value_name = "FILE", default_value = "report.html")]
    pub output: PathBuf,
    #[command(flatten)]
    pub window: WindowFlag,
    #[command(flatten)]
    pub known: KnownField,
    /// Also write each plot as an SVG file into this directory.
    #[arg(long, value_name = "DIR")]
    pub svg: Option<PathBuf>,
    #[command(flatten)]
    pub field_flags: FieldFlags,
    #[command(flatten)]
    pub judge: JudgeFlags,
    #[command(flatten)]
    pub gyro: GyroFlags,
    #[command(flatten)]
    pub accel: AccelFlags,
    /// A vehicle that turns level: the level-turn calibration's report, with the ellipse in
    /// the plane of turning (docs/vehicle.md). Chosen by itself as `fit` chooses it.
    #[arg(long)]
    pub vehicle: bool,
    /// On the level-turn path: a column of known headings, and the deviation curve against
    /// it drawn.
    #[arg(long, value_name = "NAME")]
    pub heading_column: Option<String>,
    /// The --heading-column is from true north (a GPS course): the site's declination
    /// (--lat --lon) turns it to magnetic.
    #[arg(long, requires = "heading_column")]
    pub heading_true: bool,
    /// The compass's mounting on the vehicle, as COMPASS_ORIENT names it (NONE, YAW_90,
    /// ROLL_180, …, or 0–40): which way is down for level turns without an accelerometer,
    /// and which axis is forward in their headings; written into the calibration.
    #[arg(long, value_name = "ROTATION")]
    pub mount: Option<String>,
    /// On the level-turn path: reject when the heading error predicted is over this,
    /// degrees (default 2).
    #[arg(long, value_name = "DEG")]
    pub max_heading_error: Option<f64>,
}

#[derive(Args, Debug)]
pub struct ApplyArgs {
    /// Calibration JSON written by `magfit fit -o` (fields offset, matrix, field).
    #[arg(long, value_name = "FILE")]
    pub calibration: PathBuf,
    #[command(flatten)]
    pub input: InputArgs,
    /// Write the calibrated CSV here instead of standard output.
    #[arg(short, long, value_name = "FILE")]
    pub output: Option<PathBuf>,
    #[command(flatten)]
    pub accel: AccelFlags,
    #[command(flatten)]
    pub site: SiteFlags,
    /// The axis of the accelerometer whose heading `heading_deg` gives: x, y, z, -x, -y or -z.
    #[arg(long, value_name = "AXIS", default_value = "x", allow_hyphen_values = true)]
    pub forward: String,
    /// The compass's mounting on the vehicle (COMPASS_ORIENT's names or numbers): the
    /// heading is of the vehicle's forward, the mounting's x (default: the calibration's).
    #[arg(long, value_name = "ROTATION")]
    pub mount: Option<String>,
}

#[derive(Args, Debug, Clone)]
pub struct SimulateArgs {
    /// Field strength, output units.
    #[arg(long, default_value_t = 50.0, conflicts_with = "lat")]
    pub field: f64,
    /// Field inclination in degrees (positive down), −90 to 90.
    #[arg(long, default_value_t = 60.0, allow_hyphen_values = true, conflicts_with = "lat")]
    pub inclination: f64,
    /// Hard-iron offset x,y,z in output units.
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_triple, allow_hyphen_values = true)]
    pub offset: Option<[f64; 3]>,
    /// Symmetric soft iron as xx,yy,zz,xy,xz,yz (identity when omitted).
    #[arg(long, value_name = "XX,YY,ZZ,XY,XZ,YZ", value_parser = parse_six, allow_hyphen_values = true)]
    pub soft_iron: Option<[f64; 6]>,
    /// Non-orthogonality angles in degrees: y towards x, z towards x, z towards y.
    #[arg(long, value_name = "A,B,C", value_parser = parse_triple, allow_hyphen_values = true)]
    pub non_orthogonality: Option<[f64; 3]>,
    /// Draw the distortion at random from the seed (offset up to ±1.5 F, soft-iron
    /// eigenvalues 0.6–1.6, non-orthogonality ±2°); explicit flags override its parts.
    #[arg(long)]
    pub random_distortion: bool,
    /// Noise σ per axis, output units.
    #[arg(long, default_value_t = 0.5)]
    pub noise: f64,
    /// Number of samples.
    #[arg(long, short = 'n', default_value_t = 1000)]
    pub samples: usize,
    /// Random seed; the output is identical for the same seed and flags.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Coverage pattern: full, walk, cap:DEG, band:DEG, circles:K, plane.
    #[arg(long, default_value = "full")]
    pub coverage: String,
    /// Write the true distortion and the exact calibration that undoes it (JSON).
    #[arg(long, value_name = "FILE")]
    pub truth: Option<PathBuf>,
    /// Write the samples here instead of standard output.
    #[arg(short, long, value_name = "FILE")]
    pub output: Option<PathBuf>,
    /// Share of samples replaced by gross spikes (the reading plus 0.5–5 × the field).
    #[arg(long, value_name = "F", default_value_t = 0.0)]
    pub outliers: f64,
    /// A glitch: zeros, stuck or overflow (−4096 on every axis), taking --glitch-share.
    #[arg(long, value_enum)]
    pub glitch: Option<GlitchArg>,
    /// Share of samples the glitch takes.
    #[arg(long, value_name = "F", default_value_t = 0.01)]
    pub glitch_share: f64,
    /// A disturbed stretch: from sample START, LEN samples whose field magnitude is
    /// (1 + SIZE) times the Earth's.
    #[arg(long, value_name = "START:LEN:SIZE")]
    pub disturbance: Option<String>,
    /// Clip every axis at ± this level, output units.
    #[arg(long, value_name = "LEVEL")]
    pub saturate: Option<f64>,
    /// Offset drift along x over the recording, as a multiple of the field.
    #[arg(long, value_name = "RATE", default_value_t = 0.0, allow_hyphen_values = true)]
    pub drift: f64,
    /// Correlated noise: AR(1) with this correlation from one sample to the next (0–0.999;
    /// σ stays --noise).
    #[arg(long, value_name = "RHO", default_value_t = 0.0, allow_hyphen_values = true)]
    pub correlation: f64,
    /// A slow wander of the field strength (a hand carrying the sensor through a room's
    /// gradients), RMS as a fraction of the field.
    #[arg(long, value_name = "F", default_value_t = 0.0, allow_hyphen_values = true)]
    pub wander: f64,
    /// The wander's correlation time, samples.
    #[arg(long, value_name = "SAMPLES", default_value_t = 200.0, allow_hyphen_values = true)]
    pub wander_time: f64,
    /// A distortion the ellipsoid cannot represent (degree-2 terms), RMS as a fraction of
    /// the field.
    #[arg(long, value_name = "F", default_value_t = 0.0, allow_hyphen_values = true)]
    pub misfit: f64,
    /// Write the samples as a board streams them: in --line-format, one line at a time at
    /// --rate, flushed (for `magfit live -` without hardware).
    #[arg(long)]
    pub stream: bool,
    /// Lines per second with --stream (0: as fast as they can be written).
    #[arg(long, value_name = "HZ", default_value_t = 50.0)]
    pub rate: f64,
    /// The lines of --stream: raw (MotionCal's Raw:, counts of 0.1 µT with the field in
    /// µT), uni (MotionCal's Uni:, µT) or csv (x,y,z).
    #[arg(long, value_enum, default_value_t = StreamLines::Raw)]
    pub line_format: StreamLines,
    /// Round the readings to multiples of this step, output units (a sensor's count).
    #[arg(long, value_name = "STEP", default_value_t = 0.0, allow_hyphen_values = true)]
    pub quantum: f64,
    /// Also write an accelerometer at rest beside the magnetometer (ax, ay, az in m/s²,
    /// specific force) and the accelerometer's true magnetic heading of +x
    /// (ref_heading_deg): every sample is a still pose, turned at random about the field.
    #[arg(long)]
    pub accelerometer: bool,
    /// The magnetometer's rotation against the accelerometer, degrees: roll, pitch, yaw
    /// (with --accelerometer).
    #[arg(long, value_name = "R,P,Y", value_parser = parse_triple, allow_hyphen_values = true)]
    pub misalignment: Option<[f64; 3]>,
    /// Wiring: the magnetometer's axes that are the accelerometer's x, y, z, e.g. +y,+x,-z
    /// (with --accelerometer; before --misalignment).
    #[arg(long, value_name = "AXES", allow_hyphen_values = true)]
    pub axes: Option<String>,
    /// The accelerometer's noise σ per axis, m/s².
    #[arg(long, value_name = "SIGMA", default_value_t = 0.02)]
    pub acc_noise: f64,
    /// A vehicle's drive instead of a tumble: TURNS full circles in level turns (negative:
    /// anticlockwise), with an accelerometer (as --accelerometer writes) and the pitch and
    /// roll of --tilt; --misalignment is the compass's mounting on the vehicle.
    #[arg(long, value_name = "TURNS", allow_hyphen_values = true, conflicts_with = "accelerometer")]
    pub drive: Option<f64>,
    /// The drive's pitch and roll, degrees (amplitude of their slow swings).
    #[arg(long, value_name = "DEG", default_value_t = 2.0, requires = "drive")]
    pub tilt: f64,
    /// With --drive: write the vehicle's attitude too (q_w, q_x, q_y, q_z: body to
    /// north-east-down, from true north with a site), as a flight log's are read.
    #[arg(long, requires = "drive")]
    pub attitude: bool,
    /// With --drive: the field the motors' current adds, units of the field per ampere on
    /// the magnetometer's x, y, z; the current (5–35 A) is written as current_a.
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_triple, allow_hyphen_values = true, requires = "drive")]
    pub motor_field: Option<[f64; 3]>,
    /// With --drive: write the GPS course (gps_course_deg, from true north) with this noise,
    /// degrees (1σ).
    #[arg(long, value_name = "DEG", requires = "drive")]
    pub course_noise: Option<f64>,
    /// A site: the field's strength (µT) and inclination are the World Magnetic Model's
    /// there, instead of --field and --inclination; its declination goes into --truth.
    #[command(flatten)]
    pub site: SiteFlags,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum GlitchArg {
    Zeros,
    Stuck,
    Overflow,
}

#[derive(Args, Debug)]
pub struct CleanArgs {
    #[command(flatten)]
    pub input: InputArgs,
    /// Write here instead of standard output.
    #[arg(short, long, value_name = "FILE")]
    pub output: Option<PathBuf>,
    /// Write every row with a column `outlier` (empty, or the kind found) instead of the inliers only.
    #[arg(long)]
    pub flag: bool,
    #[command(flatten)]
    pub known: KnownField,
}

fn parse_list<const N: usize>(s: &str) -> Result<[f64; N], String> {
    let v: Result<Vec<f64>, _> = s.split(',').map(|p| p.trim().parse::<f64>()).collect();
    match v {
        Ok(v) if v.len() == N && v.iter().all(|x| x.is_finite()) => Ok(v.try_into().expect("length checked")),
        _ => Err(format!("expected {N} comma-separated finite numbers")),
    }
}

fn parse_triple(s: &str) -> Result<[f64; 3], String> {
    parse_list::<3>(s)
}

fn parse_six(s: &str) -> Result<[f64; 6], String> {
    parse_list::<6>(s)
}

/// `live --line-format`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum LiveFormat {
    /// Told by each line.
    Auto,
    /// MotionCal's `Raw:ax,ay,az,gx,gy,gz,mx,my,mz`, integer counts, 0.1 µT per count.
    Raw,
    /// MotionCal's `Uni:…`, the magnetometer in µT.
    Uni,
    /// Numbers, the last three the reading.
    Xyz,
    /// CSV under a header naming the magnetometer's columns.
    Csv,
}

/// `live --format`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum LiveOutput {
    /// The terminal UI (JSON lines anyway when standard output is not a terminal).
    Text,
    /// One JSON object per refit.
    JsonLines,
}

/// `magfit live --save-format`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum LiveSave {
    /// What `magfit fit -o` writes and `magfit apply` reads.
    Json,
    /// A C header.
    C,
    /// Rust constants.
    Rust,
}

#[derive(Args, Debug)]
pub struct LiveArgs {
    /// Where the lines come from: - for standard input, or a file (or --port).
    #[arg(required_unless_present = "port", conflicts_with = "port")]
    pub source: Option<String>,
    /// Read a serial port (a board's USB serial: /dev/ttyACM0, /dev/ttyUSB0, COM3).
    #[arg(long, value_name = "PATH")]
    pub port: Option<String>,
    /// The serial port's speed.
    #[arg(long, value_name = "N", default_value_t = 115_200)]
    pub baud: u32,
    /// At the end, send the calibration back on --port in this board protocol: motioncal
    /// (MotionCal's 68-byte packet, which PJRC's and Adafruit's sketches store; needs
    /// Raw: or Uni: lines, whose units are µT).
    #[arg(long, value_enum, value_name = "PROTOCOL", requires = "port")]
    pub send: Option<SendProtocol>,
    /// Keep reading the file as another program appends to it (until interrupted or
    /// --auto-stop).
    #[arg(long)]
    pub follow: bool,
    /// How lines are read.
    #[arg(long, value_enum, default_value_t = LiveFormat::Auto)]
    pub line_format: LiveFormat,
    /// Samples kept to cover the sphere (bounded memory, whatever the stream's length):
    /// by default every sample up to 30 000, what the batch fit would use.
    #[arg(long, value_name = "N", default_value_t = magfit::stream::HOST_CAPACITY)]
    pub capacity: usize,
    /// The calibration file's format (default: by the extension of -o, as `fit -o`;
    /// JSON when it says none).
    #[arg(long, value_enum, value_name = "FORMAT")]
    pub save_format: Option<LiveSave>,
    /// Refit after this many new samples.
    #[arg(long, value_name = "K", default_value_t = magfit::stream::REFIT_EVERY)]
    pub refit_every: usize,
    /// Stop when it is good enough: two refits in a row accept, each predicting at most
    /// 0.55 of the limit.
    #[arg(long)]
    pub auto_stop: bool,
    /// Write the last calibration here, as `fit -o` does (JSON, or C / Rust by extension);
    /// the terminal UI saves to magfit-live.json without it.
    #[arg(short, long, value_name = "FILE")]
    pub output: Option<PathBuf>,
    /// Write every line as it arrives to this file (flushed line by line).
    #[arg(long, value_name = "FILE")]
    pub record: Option<PathBuf>,
    #[command(flatten)]
    pub known: KnownField,
    #[command(flatten)]
    pub judge: JudgeFlags,
    /// Output on standard output.
    #[arg(long, value_enum, default_value_t = LiveOutput::Text)]
    pub format: LiveOutput,
}

/// `simulate --line-format`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum StreamLines {
    Raw,
    Uni,
    Csv,
}

/// `live --send`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum SendProtocol {
    Motioncal,
}
