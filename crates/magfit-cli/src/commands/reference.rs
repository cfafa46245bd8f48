//! `magfit evaluate --reference DIR`: the blind judgement against each recording's own
//! orientation-aided truth (the lab's `reference` module), as a table.

use crate::args::{EvaluateArgs, Format};
use crate::error::CliError;
use crate::input::{self, Column};
use crate::output::pct;
use magfit::nalgebra::{UnitQuaternion, Vector3};
use magfit_lab::reference::{score_trial, summarise, Columns, Scored, Summary, Trial};
use rayon::prelude::*;
use std::fmt::Write;
use std::path::Path;

fn names(list: &[&str]) -> Vec<Column> {
    list.iter().map(|n| Column::Name(n.to_string())).collect()
}

fn trial(path: &Path, args: &EvaluateArgs) -> Result<Trial, CliError> {
    let file = path.display().to_string();
    let samples = input::read(&file, None)?;
    let time = samples.layout.time.ok_or_else(|| {
        CliError::input(&file, None, "a recording with a reference needs a time column".into())
    })?;
    let mut wanted = vec![Column::Index(time + 1)];
    wanted.extend(names(&[
        "quat_w", "quat_x", "quat_y", "quat_z", "pos_x_m", "pos_y_m", "pos_z_m", "movement",
    ]));
    let t = input::read_columns(&samples, &file, &wanted)?;
    let times: Vec<f64> = t[0].iter().map(|v| v.unwrap_or(f64::NAN)).collect();
    let rotations: Vec<Option<UnitQuaternion<f64>>> =
        (0..times.len()).map(|i| super::rotation(t[1][i], t[2][i], t[3][i], t[4][i])).collect();
    let positions: Vec<Option<Vector3<f64>>> =
        (0..times.len()).map(|i| Some(Vector3::new(t[5][i]?, t[6][i]?, t[7][i]?))).collect();
    let movement: Vec<bool> = t[8].iter().map(|m| m.is_some_and(|m| m != 0.0)).collect();
    let columns = Columns {
        times: &times,
        readings: &samples.points,
        rotations: &rotations,
        positions: Some(&positions),
        movement: &movement,
    };
    let options = magfit::Options {
        judge: magfit::judge::JudgeOptions { max_error: args.max_error, ..Default::default() },
        ..magfit::Options::default()
    };
    let name = path.file_stem().map_or(file.clone(), |s| s.to_string_lossy().into_owned());
    score_trial(&name, &columns, &args.sizes, args.thin, &options)
        .map_err(|e| CliError::input(&file, None, e.to_string()))
}

#[derive(serde::Serialize)]
struct Document {
    max_error: f64,
    thin: usize,
    trials: Vec<Trial>,
    /// Per window size, over every trial.
    windows: Vec<(usize, Summary)>,
}

pub fn run(args: &EvaluateArgs, dir: &Path) -> Result<String, CliError> {
    if args.sizes.iter().any(|&n| n < 10) || args.thin == 0 {
        return Err(CliError::input(
            "--sizes",
            None,
            "windows of at least 10 samples, --thin at least 1".into(),
        ));
    }
    let files: Vec<_> = super::evaluate::recordings_in(dir)?
        .into_iter()
        .filter(|p| p.extension().is_some_and(|e| e.eq_ignore_ascii_case("csv")))
        .collect();
    let trials: Vec<Trial> = files.par_iter().map(|p| trial(p, args)).collect::<Result<_, _>>()?;
    let windows: Vec<(usize, Summary)> = args
        .sizes
        .iter()
        .map(|&n| {
            let all: Vec<Scored> = trials
                .iter()
                .flat_map(|t| t.windows.iter().filter(|(k, _)| *k == n).flat_map(|(_, w)| w.clone()))
                .collect();
            (n, summarise(&all, args.max_error))
        })
        .collect();
    let doc = Document { max_error: args.max_error, thin: args.thin, trials, windows };
    Ok(match args.format {
        Format::Json => serde_json::to_string_pretty(&doc).expect("plain data serialises") + "\n",
        Format::JsonLines => serde_json::to_string(&doc).expect("plain data serialises") + "\n",
        Format::Text => text(&doc),
    })
}

fn scored(s: &Scored) -> String {
    format!(
        "{:>7} {:>7} {} {:>7} {}",
        s.actual.map_or("-".into(), pct),
        s.predicted.map_or("-".into(), pct),
        if s.accepted { "ACCEPT" } else { "reject" },
        s.balanced.map_or("-".into(), pct),
        s.thinned.map_or("-".into(), |(e, p, a)| format!(
            "{:>7} {:>7} {}",
            pct(e),
            p.map_or("-".into(), pct),
            if a { "ACCEPT" } else { "reject" }
        ))
    )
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
        "{:<36} {:>6} {:>6} {:>7} {:>6} {:>13} | {:^32} | {:^32}",
        "recording",
        "lag ms",
        "res",
        "field",
        "|G|/m",
        "halves ε",
        "whole file (ε pred verdict bal.)",
        "movement only"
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
        "{:>6} {:>7} {:>5} {:>6} {:>6} {:>6} {:>8} {:>16} {:>8} {:>10} {:>8}",
        "N",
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
    for (n, w) in &doc.windows {
        let _ = writeln!(
            s,
            "{:>6} {:>7} {:>5} {:>6.3} {:>6.3} {:>7.3} {:>8} {:>16} {:>8} {:>10} {:>8.2}",
            n,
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
