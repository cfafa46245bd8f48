//! `magfit experiment`: the paper's section-4 experiment ([`crate::experiment`]) as the
//! files the command writes — `experiment.json`, `experiment.csv` — its table for people,
//! and what its figure (Fig. 5) plots.

use crate::experiment::{experiment, Experiment, GROUP, MSE_LIMIT};
use magfit::judge::JudgeOptions;
use magfit_io::output::JudgementJson;
use serde::Serialize;
use std::fmt::Write;
use std::path::Path;

#[derive(Serialize)]
struct GroupJson {
    group: usize,
    /// eq. 5 MSE of the group's calibration over all 3000 samples, |H| = 1.
    actual_mse: Option<f64>,
    /// Full-sphere vector error ε of the group's calibration.
    actual_error: Option<f64>,
    /// The paper's label: 1 when actual_mse < 0.02.
    label: u8,
    judgement: JudgementJson,
}

#[derive(Serialize)]
struct ExperimentJson {
    seed: u64,
    samples: usize,
    group_size: usize,
    mse_limit: f64,
    groups: Vec<GroupJson>,
}

/// One line of the figure: its legend, a value per group (`None`: none), its colour (RGB).
#[derive(Debug, Clone, PartialEq)]
pub struct FigureSeries {
    /// The legend.
    pub name: &'static str,
    /// A value per group.
    pub values: Vec<Option<f64>>,
    /// Red, green, blue.
    pub colour: [u8; 3],
}

/// The paper's Fig. 5: actual and predicted error per group, on a log scale.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    /// The title.
    pub title: &'static str,
    /// Actual ε, the fuzzy prediction (the paper's) and the information-based one.
    pub series: Vec<FigureSeries>,
    /// Each group's label, written under it.
    pub labels: Vec<String>,
    /// The horizontal lines: the judge's limit and the paper's (√0.02).
    pub limits: Vec<(&'static str, f64)>,
}

/// The experiment run, with its documents.
pub struct ExperimentReport {
    /// The table for people (without the line naming the files written).
    pub table: String,
    /// `experiment.json`.
    pub json: String,
    /// `experiment.csv`.
    pub csv: String,
    /// What `fig5.svg` shows.
    pub figure: Figure,
}

/// The files, in the order they are written.
pub const FILES: [&str; 3] = ["experiment.json", "experiment.csv", "fig5.svg"];

fn opt(x: Option<f64>) -> String {
    x.map_or("-".to_string(), |v| format!("{v:.3e}"))
}

/// Run the experiment for `seed` under the judge's `options`, and write its documents.
pub fn experiment_report(seed: u64, options: &JudgeOptions) -> ExperimentReport {
    let e: Experiment = experiment(seed, options);
    let groups: Vec<GroupJson> = e
        .groups
        .iter()
        .map(|g| GroupJson {
            group: g.number,
            actual_mse: g.mse,
            actual_error: g.epsilon,
            label: u8::from(g.label),
            judgement: JudgementJson::new(&g.judgement),
        })
        .collect();
    let mut table = String::new();
    let _ = writeln!(
        table,
        "The paper's experiment (seed {}): {} samples of a hand rotation, groups of {}; groups 1 and 9 narrow",
        seed,
        e.samples.len(),
        GROUP
    );
    let header = "group,start,end,x_norm,y_norm,z_norm,fit_residual,actual_mse,actual_error,fuzzy_error,predicted_error,label,verdict";
    let mut csv = format!("{header}\n");
    let _ = writeln!(
        table,
        "{:>5} {:>11} {:>6} {:>6} {:>6} {:>10} {:>10} {:>10} {:>10} {:>10} {:>5}  verdict",
        "group", "samples", "X", "Y", "Z", "residual", "MSE", "ε", "fuzzy", "predicted", "label"
    );
    for (g, j) in e.groups.iter().zip(&groups) {
        let jj = &j.judgement;
        let residual = g.judgement.fit.as_ref().ok().map(|f| f.residual_rms);
        let verdict = format!("{:?}", jj.verdict).to_lowercase();
        // One row of values, written twice: aligned for people, plain for the CSV.
        let indices = [jj.indices.x_norm, jj.indices.y_norm, jj.indices.z_norm];
        let errors = [residual, g.mse, g.epsilon, Some(jj.fuzzy_error), jj.predicted_error];
        let _ = writeln!(
            table,
            "{:>5} {:>5}-{:<5} {} {} {:>5}  {verdict}",
            g.number,
            jj.start,
            jj.end,
            indices.map(|v| format!("{v:>6.3}")).join(" "),
            errors.map(|v| format!("{:>10}", opt(v))).join(" "),
            j.label
        );
        let plain = |v: Option<f64>| v.map_or(String::new(), |v| v.to_string());
        let _ = writeln!(
            csv,
            "{},{},{},{},{},{},{verdict}",
            g.number,
            jj.start,
            jj.end,
            indices.map(|v| v.to_string()).join(","),
            errors.map(plain).join(","),
            j.label
        );
    }
    let figure = Figure {
        title: "Actual and predicted error per group (label 1 = reasonable, MSE < 0.02)",
        series: vec![
            FigureSeries {
                name: "actual ε",
                values: e.groups.iter().map(|g| g.epsilon).collect(),
                colour: [0, 0, 0],
            },
            FigureSeries {
                name: "fuzzy (paper)",
                values: e.groups.iter().map(|g| Some(g.judgement.fuzzy_error)).collect(),
                colour: [200, 40, 40],
            },
            FigureSeries {
                name: "information-based",
                values: e.groups.iter().map(|g| g.judgement.predicted_error).collect(),
                colour: [30, 90, 200],
            },
        ],
        labels: e.groups.iter().map(|g| format!("label {}", u8::from(g.label))).collect(),
        limits: vec![("max error", options.max_error), ("paper's limit √0.02", MSE_LIMIT.sqrt())],
    };
    let json =
        ExperimentJson { seed, samples: e.samples.len(), group_size: GROUP, mse_limit: MSE_LIMIT, groups };
    let json = serde_json::to_string_pretty(&json).expect("plain data") + "\n";
    ExperimentReport { table, json, csv, figure }
}

impl ExperimentReport {
    /// The table for people, ending with the line that names the files written in `dir`.
    pub fn text(&self, dir: &Path) -> String {
        format!("{}wrote {}\n", self.table, FILES.map(|f| dir.join(f).display().to_string()).join(", "))
    }
}
