//! `magfit evaluate --stream`: when live calibration stops, magfit's rule against
//! stopping at the first accept and against MotionCal's rule, on the same simulated
//! hand-held streams (`magfit_lab::stopping`).

use crate::args::{EvaluateArgs, Format};
use crate::error::CliError;
use crate::output::pct;
use magfit::stream::{Settle, StreamOptions};
use magfit_lab::stopping::{median_speedup, run_stream, stream_cases, summarise, RuleSummary, StreamRun};
use rayon::prelude::*;
use serde::Serialize;
use std::fmt::Write;

#[derive(Serialize)]
struct RuleJson {
    rule: &'static str,
    stopped: usize,
    over_the_limit: usize,
    worst_error: f64,
    median_samples_walk: Option<u64>,
    median_samples_full: Option<u64>,
}

#[derive(Serialize)]
struct StreamJson {
    coverage: String,
    seed: u64,
    settled: Option<[f64; 2]>,
    first_accept: Option<[f64; 2]>,
    motioncal: Option<[f64; 2]>,
    final_error: f64,
}

#[derive(Serialize)]
struct StoppingJson {
    streams: usize,
    max_error: f64,
    settle_refits: usize,
    settle_margin: f64,
    refit_every: usize,
    rules: Vec<RuleJson>,
    /// Median over streams both stopped on of MotionCal's samples over magfit's.
    median_speedup_over_motioncal: Option<f64>,
    runs: Vec<StreamJson>,
}

pub fn run(args: &EvaluateArgs) -> Result<String, CliError> {
    if args.seeds == 0 || args.settle_refits == 0 || args.refit_every == 0 {
        return Err(CliError::input(
            "--stream",
            None,
            "--seeds, --settle-refits and --refit-every must be at least 1".into(),
        ));
    }
    if !(args.settle_margin > 0.0 && args.settle_margin <= 1.0) {
        return Err(CliError::input("--settle-margin", None, "must be in (0, 1]".into()));
    }
    if args.capacity < 100 {
        return Err(CliError::input("--capacity", None, "at least 100".into()));
    }
    let mut options = StreamOptions {
        capacity: args.capacity,
        refit_every: args.refit_every,
        settle: Settle { refits: args.settle_refits, margin: args.settle_margin },
        ..StreamOptions::default()
    };
    options.judge.max_error = args.max_error;
    let runs: Vec<StreamRun> = stream_cases(args.first_seed, args.seeds)
        .into_par_iter()
        .map(|(c, s)| run_stream(c, s, options))
        .collect();
    let rules = [
        ("magfit live (stopping rule)", summarise(&runs, args.max_error, |r| r.settled)),
        ("magfit, first accept", summarise(&runs, args.max_error, |r| r.first_accept)),
        ("MotionCal's rule", summarise(&runs, args.max_error, |r| r.motioncal)),
    ];
    let speedup = median_speedup(&runs);
    if args.format == Format::Json {
        let pair = |s: Option<magfit_lab::stopping::Stop>| s.map(|s| [s.samples as f64, s.error]);
        let json = StoppingJson {
            streams: runs.len(),
            max_error: args.max_error,
            settle_refits: args.settle_refits,
            settle_margin: args.settle_margin,
            refit_every: args.refit_every,
            rules: rules
                .iter()
                .map(|(name, s)| RuleJson {
                    rule: name,
                    stopped: s.stopped,
                    over_the_limit: s.over,
                    worst_error: s.worst,
                    median_samples_walk: s.median_walk,
                    median_samples_full: s.median_full,
                })
                .collect(),
            median_speedup_over_motioncal: speedup,
            runs: runs
                .iter()
                .map(|r| StreamJson {
                    coverage: r.coverage.to_string(),
                    seed: r.seed,
                    settled: pair(r.settled),
                    first_accept: pair(r.first_accept),
                    motioncal: pair(r.motioncal),
                    final_error: r.final_error,
                })
                .collect(),
        };
        return Ok(serde_json::to_string_pretty(&json).expect("plain data serialises") + "\n");
    }
    Ok(text(&runs, &rules, speedup, args))
}

fn text(
    runs: &[StreamRun],
    rules: &[(&str, RuleSummary)],
    speedup: Option<f64>,
    args: &EvaluateArgs,
) -> String {
    let mut t = String::new();
    let _ = writeln!(
        t,
        "{} simulated hand-held streams of {} samples (field 500 counts, noise 3; {} seeds of each coverage); \
         stopping rule: {} refits in a row accept with a prediction ≤ {} × {}, a refit every {} samples",
        runs.len(),
        magfit_lab::stopping::STREAM_SAMPLES,
        args.seeds,
        args.settle_refits,
        args.settle_margin,
        pct(args.max_error),
        args.refit_every,
    );
    let _ = writeln!(t);
    let _ = writeln!(
        t,
        "{:<28} {:>8} {:>14} {:>8}   median samples to the stop (walk / full)",
        "rule", "stopped", "ε > limit", "worst ε"
    );
    let n = |m: Option<u64>| m.map_or("-".to_string(), |m| m.to_string());
    for (name, s) in rules {
        let _ = writeln!(
            t,
            "{:<28} {:>8} {:>14} {:>8}   {} / {}",
            name,
            format!("{}/{}", s.stopped, runs.len()),
            s.over,
            pct(s.worst),
            n(s.median_walk),
            n(s.median_full)
        );
    }
    if let Some(x) = speedup {
        let _ = writeln!(
            t,
            "\nmagfit stops {x:.1}× sooner than MotionCal's rule (median over the streams both stop on)"
        );
    }
    let _ = writeln!(
        t,
        "\nper coverage: stopped (magfit live / MotionCal), median ε at the stop, median ε at the end"
    );
    for c in magfit_lab::stopping::STREAM_COVERAGES {
        let these: Vec<&StreamRun> = runs.iter().filter(|r| r.coverage == c).collect();
        let median = |mut v: Vec<f64>| {
            v.sort_by(f64::total_cmp);
            if v.is_empty() {
                "-".to_string()
            } else {
                pct(v[v.len() / 2])
            }
        };
        let stopped = |f: &dyn Fn(&StreamRun) -> Option<magfit_lab::stopping::Stop>| {
            these.iter().filter(|r| f(r).is_some()).count()
        };
        let _ = writeln!(
            t,
            "  {:<12} {} / {} of {}   at the stop {} / {}   at the end {}",
            c.to_string(),
            stopped(&|r| r.settled),
            stopped(&|r| r.motioncal),
            these.len(),
            median(these.iter().filter_map(|r| r.settled.map(|s| s.error)).collect()),
            median(these.iter().filter_map(|r| r.motioncal.map(|s| s.error)).collect()),
            median(these.iter().map(|r| r.final_error).collect()),
        );
    }
    t
}
