//! `magfit evaluate --reference DIR`: each recording of `DIR` read with its reference
//! orientation, positions, movement flags and gyroscope, scored by [`crate::reference`]
//! (the blind judgement against the recording's own orientation-aided truth) or, with
//! `--heading`, by [`crate::heading`]; and the tables of both.

use crate::heading::{score_heading, HeadingColumns, HeadingTrial};
use crate::reference::{score_trial, summarise, Columns, Scored, Summary, Trial};
use magfit::nalgebra::{UnitQuaternion, Vector3};
use magfit_io::input::{self, Column};
use magfit_io::output::pct;
use magfit_io::Error;
use rayon::prelude::*;
use std::fmt::Write;
use std::path::Path;

/// How a row's `w, x, y, z` quaternion columns become a rotation (`None`: not one).
pub type Rotation = fn(Option<f64>, Option<f64>, Option<f64>, Option<f64>) -> Option<UnitQuaternion<f64>>;

/// What `magfit evaluate --reference` scores: the flags, under the same names.
#[derive(Debug, Clone)]
pub struct ReferenceOptions {
    /// The limit on ε of the verdicts.
    pub max_error: f64,
    /// Window sizes, samples.
    pub sizes: Vec<usize>,
    /// Every `thin`-th movement row makes a window's samples.
    pub thin: usize,
    /// Score the heading instead (`--heading`).
    pub heading: bool,
    /// The quaternion columns' rule: the same as every other command's.
    pub rotation: Rotation,
}

/// The scored recordings, as a document.
pub enum ReferenceReport {
    /// The blind judgement against the truths.
    Judgement(Document),
    /// The heading against the reference's (`--heading`).
    Heading(Vec<HeadingTrial>),
}

/// The blind judgement's document.
#[derive(serde::Serialize)]
pub struct Document {
    max_error: f64,
    thin: usize,
    trials: Vec<Trial>,
    /// Per window size, over every trial.
    windows: Vec<(usize, Summary)>,
    /// The same with the gyroscope, when the recordings have one.
    gyro_windows: Vec<(usize, Summary)>,
}

fn names(list: &[&str]) -> Vec<Column> {
    list.iter().map(|n| Column::Name(n.to_string())).collect()
}

/// Columns of a file, one value per row (`None`: empty).
type Table = Vec<Vec<Option<f64>>>;

/// The recording's samples, and its time column first among `wanted`'s columns, read.
fn read(file: &str, wanted: &[&str]) -> Result<(input::Samples, Table), Error> {
    let samples = input::read(file, None)?;
    let time = samples
        .layout
        .time
        .ok_or_else(|| Error::input(file, None, "a recording with a reference needs a time column".into()))?;
    let mut columns = vec![Column::Index(time + 1)];
    columns.extend(names(wanted));
    let table = input::read_columns(&samples, &magfit_io::Source::from_arg(file), &columns)?;
    Ok((samples, table))
}

fn trial(path: &Path, o: &ReferenceOptions) -> Result<Trial, Error> {
    let file = path.display().to_string();
    let (samples, t) =
        read(&file, &["quat_w", "quat_x", "quat_y", "quat_z", "pos_x_m", "pos_y_m", "pos_z_m", "movement"])?;
    let has_gyro = samples.layout.header.as_ref().is_some_and(|h| h.iter().any(|n| n == "gyr_x"));
    let times: Vec<f64> = t[0].iter().map(|v| v.unwrap_or(f64::NAN)).collect();
    let rotations: Vec<Option<UnitQuaternion<f64>>> =
        (0..times.len()).map(|i| (o.rotation)(t[1][i], t[2][i], t[3][i], t[4][i])).collect();
    let positions: Vec<Option<Vector3<f64>>> =
        (0..times.len()).map(|i| Some(Vector3::new(t[5][i]?, t[6][i]?, t[7][i]?))).collect();
    let movement: Vec<bool> = t[8].iter().map(|m| m.is_some_and(|m| m != 0.0)).collect();
    let gyro: Option<Vec<Vector3<f64>>> = if has_gyro {
        let g = input::read_columns(
            &samples,
            &magfit_io::Source::from_arg(&file),
            &names(&["gyr_x", "gyr_y", "gyr_z"]),
        )?;
        // A missing rate is not a rate of zero: the aided fit refuses it (and the blind stands).
        let rate = |k: usize, i: usize| g[k][i].unwrap_or(f64::NAN);
        Some((0..times.len()).map(|i| Vector3::new(rate(0, i), rate(1, i), rate(2, i))).collect())
    } else {
        None
    };
    let columns = Columns {
        times: &times,
        readings: &samples.points,
        rotations: &rotations,
        positions: Some(&positions),
        movement: &movement,
        gyro: gyro.as_deref(),
    };
    let options = magfit::Options {
        judge: magfit::judge::JudgeOptions { max_error: o.max_error, ..Default::default() },
        ..magfit::Options::default()
    };
    let name = path.file_stem().map_or(file.clone(), |s| s.to_string_lossy().into_owned());
    score_trial(&name, &columns, &o.sizes, o.thin, &options)
        .map_err(|e| Error::input(&file, None, e.to_string()))
}

/// The heading table (`--heading`): one recording.
fn heading_trial(path: &Path, o: &ReferenceOptions) -> Result<HeadingTrial, Error> {
    let file = path.display().to_string();
    let (samples, t) = read(
        &file,
        &[
            "quat_w", "quat_x", "quat_y", "quat_z", "pos_x_m", "pos_y_m", "pos_z_m", "movement", "acc_x",
            "acc_y", "acc_z", "gyr_x", "gyr_y", "gyr_z",
        ],
    )?;
    let n = t[0].len();
    let times: Vec<f64> = t[0].iter().map(|v| v.unwrap_or(f64::NAN)).collect();
    let rotations: Vec<Option<UnitQuaternion<f64>>> =
        (0..n).map(|i| (o.rotation)(t[1][i], t[2][i], t[3][i], t[4][i])).collect();
    let triple = |k: usize, i: usize| Some(Vector3::new(t[k][i]?, t[k + 1][i]?, t[k + 2][i]?));
    let positions: Vec<Option<Vector3<f64>>> = (0..n).map(|i| triple(5, i)).collect();
    let movement: Vec<bool> = t[8].iter().map(|m| m.is_some_and(|m| m != 0.0)).collect();
    let acc: Vec<Option<Vector3<f64>>> = (0..n).map(|i| triple(9, i)).collect();
    let gyro: Vec<Vector3<f64>> =
        (0..n).map(|i| triple(12, i).unwrap_or(Vector3::repeat(f64::NAN))).collect();
    let columns = HeadingColumns {
        times: &times,
        readings: &samples.points,
        rotations: &rotations,
        positions: Some(&positions),
        movement: &movement,
        acc: &acc,
        gyro: Some(&gyro),
    };
    let name = path.file_stem().map_or(file.clone(), |s| s.to_string_lossy().into_owned());
    score_heading(&name, &columns, &magfit::Options::default())
        .map_err(|e| Error::input(&file, None, e.to_string()))
}

/// Score every CSV recording of `dir` (in parallel): the first error stops it.
pub fn reference(dir: &Path, o: &ReferenceOptions) -> Result<ReferenceReport, Error> {
    let csv = |dir: &Path| -> Result<Vec<_>, Error> {
        Ok(crate::evaluate_report::recordings_in(dir)?
            .into_iter()
            .filter(|p| p.extension().is_some_and(|e| e.eq_ignore_ascii_case("csv")))
            .collect())
    };
    if o.heading {
        let files = csv(dir)?;
        let trials = files.par_iter().map(|p| heading_trial(p, o)).collect::<Result<_, _>>()?;
        return Ok(ReferenceReport::Heading(trials));
    }
    if o.sizes.iter().any(|&n| n < 10) || o.thin == 0 {
        return Err(Error::input(
            "--sizes",
            None,
            "windows of at least 10 samples, --thin at least 1".into(),
        ));
    }
    let files = csv(dir)?;
    let trials: Vec<Trial> = files.par_iter().map(|p| trial(p, o)).collect::<Result<_, _>>()?;
    type Summaries = (Vec<(usize, Summary)>, Vec<(usize, Summary)>);
    let (windows, gyro_windows): Summaries = o
        .sizes
        .iter()
        .map(|&n| {
            let all: Vec<Scored> = trials
                .iter()
                .flat_map(|t| t.windows.iter().filter(|(k, _)| *k == n).flat_map(|(_, w)| w.clone()))
                .collect();
            (
                n,
                summarise(&all, o.max_error),
                summarise(&with_gyro(&all), o.max_error),
                !with_gyro(&all).is_empty(),
            )
        })
        .fold((Vec::new(), Vec::new()), |(mut w, mut g): Summaries, (n, blind, gyro, any)| {
            w.push((n, blind));
            if any {
                g.push((n, gyro));
            }
            (w, g)
        });
    Ok(ReferenceReport::Judgement(Document {
        max_error: o.max_error,
        thin: o.thin,
        trials,
        windows,
        gyro_windows,
    }))
}

impl ReferenceReport {
    /// The document as pretty JSON, ending in a newline.
    pub fn json(&self) -> String {
        match self {
            ReferenceReport::Judgement(d) => serde_json::to_string_pretty(d),
            ReferenceReport::Heading(t) => serde_json::to_string_pretty(t),
        }
        .expect("plain data serialises")
            + "\n"
    }

    /// The document on one line of JSON, ending in a newline.
    pub fn json_line(&self) -> String {
        match self {
            ReferenceReport::Judgement(d) => serde_json::to_string(d),
            ReferenceReport::Heading(t) => serde_json::to_string(t),
        }
        .expect("plain data serialises")
            + "\n"
    }

    /// The table for people.
    pub fn text(&self) -> String {
        match self {
            ReferenceReport::Judgement(d) => text(d),
            ReferenceReport::Heading(t) => heading_text(t),
        }
    }
}

fn heading_text(trials: &[HeadingTrial]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "Heading of +x against the reference's at the still samples, degrees RMS after one constant offset"
    );
    let _ = writeln!(
        s,
        "{:<36} {:>6} {:>6} {:>6} {:>6} {:>6} {:>6} {:>6} | {:>6} {:>6} {:>6} {:>6} | {:>14} {:>6} {:>6} | {:>11}",
        "recording", "still", "noise", "raw", "calib", "align", "truth", "t/ref", "raw-t", "cal-t", "pred", "ε %", "alignment 95%", "mount", "error", "dip/truth"
    );
    let f = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.2}"));
    for t in trials {
        let _ = writeln!(
            s,
            "{:<36} {:>6} {:>6.2} {:>6.2} {:>6.2} {:>6} {:>6.2} {:>6.2} | {:>6.2} {:>6.2} {:>6} {:>6} | {:>14} {:>6.2} {:>6} | {:>5}/{:<5.2}",
            t.name,
            t.still,
            t.noise_deg,
            t.raw_deg,
            t.calibrated_deg,
            f(t.aligned_deg),
            t.truth_deg,
            t.truth_reference_tilt_deg,
            t.raw_part_deg,
            t.calibration_part_deg,
            f(t.predicted_deg),
            f(t.vector_error.map(|e| e * 100.0)),
            t.alignment_deg.map_or("-".into(), |(a, u)| format!("{a:.2} ± {u:.2}")),
            t.mounting_deg,
            f(t.alignment_error_deg),
            f(t.dip_deg.0),
            t.dip_deg.1
        );
    }
    s
}

fn triple(e: Option<f64>, p: Option<f64>, accepted: bool) -> String {
    format!(
        "{:>7} {:>7} {}",
        e.map_or("-".into(), pct),
        p.map_or("-".into(), pct),
        if accepted { "ACCEPT" } else { "reject" }
    )
}

/// The blind pipeline's ε, prediction and verdict; then with the gyroscope, when there is one.
fn scored(s: &Scored) -> String {
    let gyro = s.gyro.map_or(format!("{:>22}", "-"), |(e, p, a)| triple(Some(e), p, a));
    format!("{} {}", triple(s.actual, s.predicted, s.accepted), gyro)
}

/// The windows as the gyroscope-aided pipeline judged them.
fn with_gyro(scored: &[Scored]) -> Vec<Scored> {
    scored
        .iter()
        .filter_map(|s| {
            let (e, p, a) = s.gyro?;
            Some(Scored { actual: e.is_finite().then_some(e), predicted: p, accepted: a, ..*s })
        })
        .collect()
}

fn text(doc: &Document) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "Against each recording's own orientation-aided truth (movement phase, gradient fitted); ε, predicted, verdict at {}",
        pct(doc.max_error)
    );
    let _ = writeln!(
        s,
        "{:<36} {:>6} {:>6} {:>7} {:>6} {:>13} | {:^45} | {:^45}",
        "recording",
        "lag ms",
        "res",
        "field",
        "|G|/m",
        "halves ε",
        "whole file: blind, with gyroscope",
        "movement only: blind, with gyroscope"
    );
    for t in &doc.trials {
        let _ = writeln!(
            s,
            "{:<36} {:>6.1} {:>6.2} {:>7.2} {:>6.1} {:>6}/{:<6} | {} | {}",
            t.name,
            t.lag * 1e3,
            t.residual,
            t.field,
            t.gradient.unwrap_or(f64::NAN),
            pct(t.halves[0]),
            pct(t.halves[1]),
            scored(&t.whole),
            scored(&t.movement)
        );
    }
    let _ = writeln!(s, "\nWindows of every {}th movement row, consecutive:", doc.thin);
    let _ = writeln!(
        s,
        "{:>6} {:>5} {:>7} {:>5} {:>6} {:>6} {:>6} {:>8} {:>16} {:>8} {:>10} {:>8}",
        "N",
        "",
        "windows",
        "bad",
        "AUC",
        "AUC 2×",
        "bal.acc",
        "accepted",
        "over 1/1.2/1.5×",
        "worst",
        "act>pred",
        "med a/p"
    );
    for (n, w, judged) in doc
        .windows
        .iter()
        .map(|(n, w)| (n, w, "blind"))
        .chain(doc.gyro_windows.iter().map(|(n, w)| (n, w, "gyro")))
    {
        let _ = writeln!(
            s,
            "{:>6} {:>5} {:>7} {:>5} {:>6.3} {:>6.3} {:>7.3} {:>8} {:>16} {:>8} {:>10} {:>8.2}",
            n,
            judged,
            w.windows,
            w.bad,
            w.auc,
            w.auc_double,
            w.balanced_accuracy,
            w.accepted,
            format!("{}/{}/{}", w.accepted_over[0], w.accepted_over[1], w.accepted_over[2]),
            pct(w.worst_accepted),
            format!("{:.0} %", w.underpredicted * 100.0),
            w.median_ratio
        );
    }
    s
}
