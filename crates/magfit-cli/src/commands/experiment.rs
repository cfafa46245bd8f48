use crate::args::ExperimentArgs;
use crate::error::CliError;
use crate::output::JudgementJson;
use crate::plot::{per_group, Series};
use magfit_lab::experiment::{experiment, MSE_LIMIT};
use plotters::style::RGBColor;
use serde::Serialize;
use std::fmt::Write;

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

fn opt(x: Option<f64>) -> String {
    x.map_or("-".to_string(), |v| format!("{v:.3e}"))
}

pub fn run(args: &ExperimentArgs) -> Result<String, CliError> {
    let options = args.judge.options(crate::args::KnownField { field: None });
    let spinner = crate::terminal::progress(1, "experiment");
    let e = experiment(args.seed, &options);
    spinner.finish_and_clear();
    let dir = &args.out;
    std::fs::create_dir_all(dir)
        .map_err(|err| CliError::input(&dir.display().to_string(), None, format!("cannot create: {err}")))?;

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
        args.seed,
        e.samples.len(),
        magfit_lab::experiment::GROUP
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
    let labels: Vec<String> = e.groups.iter().map(|g| format!("label {}", u8::from(g.label))).collect();
    let svg = per_group(
        "Actual and predicted error per group (label 1 = reasonable, MSE < 0.02)",
        &[
            Series {
                name: "actual ε",
                values: e.groups.iter().map(|g| g.epsilon).collect(),
                colour: RGBColor(0, 0, 0),
            },
            Series {
                name: "fuzzy (paper)",
                values: e.groups.iter().map(|g| Some(g.judgement.fuzzy_error)).collect(),
                colour: RGBColor(200, 40, 40),
            },
            Series {
                name: "information-based",
                values: e.groups.iter().map(|g| g.judgement.predicted_error).collect(),
                colour: RGBColor(30, 90, 200),
            },
        ],
        &labels,
        &[("max error", options.max_error), ("paper's limit √0.02", MSE_LIMIT.sqrt())],
    );
    let json = ExperimentJson {
        seed: args.seed,
        samples: e.samples.len(),
        group_size: magfit_lab::experiment::GROUP,
        mse_limit: MSE_LIMIT,
        groups,
    };
    super::write_file(
        &dir.join("experiment.json"),
        &(serde_json::to_string_pretty(&json).expect("plain data") + "\n"),
    )?;
    super::write_file(&dir.join("experiment.csv"), &csv)?;
    super::write_file(&dir.join("fig5.svg"), &svg)?;
    let _ = writeln!(
        table,
        "wrote {}",
        ["experiment.json", "experiment.csv", "fig5.svg"]
            .map(|f| dir.join(f).display().to_string())
            .join(", ")
    );
    Ok(table)
}
