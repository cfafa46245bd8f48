//! `magfit evaluate --stream`: when live calibration stops — magfit's rule against stopping
//! at the first accept and against MotionCal's rule, on the same simulated hand-held streams
//! ([`crate::stopping`]) run on every core — and the document of it, JSON and text.

use crate::stopping::{median_speedup, run_stream_at, stream_cases, summarise, RuleSummary, Stop, StreamRun};
use magfit::stream::{Settle, StreamOptions};
use magfit_io::output::pct;
use magfit_io::Error;
use rayon::prelude::*;
use serde::Serialize;
use std::fmt::Write;

/// The streams and the rule to run: the flags of `magfit evaluate --stream`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StoppingOptions {
    /// Seeds of each coverage.
    pub seeds: u64,
    /// The first seed.
    pub first_seed: u64,
    /// Refits in a row that must accept for the rule to stop.
    pub settle_refits: usize,
    /// The share of the limit those refits' predictions must stay under.
    pub settle_margin: f64,
    /// Samples the stream keeps.
    pub capacity: usize,
    /// Samples between refits.
    pub refit_every: usize,
    /// The limit on ε.
    pub max_error: f64,
    /// The streams' noise σ, counts of the 500-count field (10: 1 µT of 50 µT).
    pub noise: f64,
}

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
    noise: f64,
    capacity: usize,
    max_error: f64,
    settle_refits: usize,
    settle_margin: f64,
    refit_every: usize,
    rules: Vec<RuleJson>,
    /// Median over streams both stopped on of MotionCal's samples over magfit's.
    median_speedup_over_motioncal: Option<f64>,
    runs: Vec<StreamJson>,
}

/// Every stream through the three rules, and each rule's record.
pub struct StoppingReport {
    options: StoppingOptions,
    runs: Vec<StreamRun>,
    rules: [(&'static str, RuleSummary); 3],
    speedup: Option<f64>,
}

/// Run the streams (the options checked first).
pub fn stopping(o: &StoppingOptions) -> Result<StoppingReport, Error> {
    if o.seeds == 0 || o.settle_refits == 0 || o.refit_every == 0 {
        return Err(Error::input(
            "--stream",
            None,
            "--seeds, --settle-refits and --refit-every must be at least 1".into(),
        ));
    }
    if !(o.settle_margin > 0.0 && o.settle_margin <= 1.0) {
        return Err(Error::input("--settle-margin", None, "must be in (0, 1]".into()));
    }
    if !(o.noise >= 0.0 && o.noise <= 100.0) {
        return Err(Error::input("--noise", None, "counts of the 500-count field, 0–100".into()));
    }
    if o.capacity < 100 {
        return Err(Error::input("--capacity", None, "at least 100".into()));
    }
    let mut options = StreamOptions {
        capacity: o.capacity,
        refit_every: o.refit_every,
        settle: Settle { refits: o.settle_refits, margin: o.settle_margin },
        ..StreamOptions::default()
    };
    options.judge.max_error = o.max_error;
    let runs: Vec<StreamRun> = stream_cases(o.first_seed, o.seeds)
        .into_par_iter()
        .map(|(c, s)| run_stream_at(c, s, o.noise, options))
        .collect();
    let rules = [
        ("magfit live (stopping rule)", summarise(&runs, o.max_error, |r| r.settled)),
        ("magfit, first accept", summarise(&runs, o.max_error, |r| r.first_accept)),
        ("MotionCal's rule", summarise(&runs, o.max_error, |r| r.motioncal)),
    ];
    let speedup = median_speedup(&runs);
    Ok(StoppingReport { options: *o, runs, rules, speedup })
}

impl StoppingReport {
    /// The document as pretty JSON, ending in a newline.
    pub fn json(&self) -> String {
        let o = &self.options;
        let pair = |s: Option<Stop>| s.map(|s| [s.samples as f64, s.error]);
        let json = StoppingJson {
            streams: self.runs.len(),
            noise: o.noise,
            capacity: o.capacity,
            max_error: o.max_error,
            settle_refits: o.settle_refits,
            settle_margin: o.settle_margin,
            refit_every: o.refit_every,
            rules: self
                .rules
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
            median_speedup_over_motioncal: self.speedup,
            runs: self
                .runs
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
        serde_json::to_string_pretty(&json).expect("plain data serialises") + "\n"
    }

    /// The table for people: each rule's stops, how much sooner magfit stops, and each
    /// coverage's stops and errors.
    pub fn text(&self) -> String {
        let (o, runs) = (&self.options, &self.runs);
        let mut t = String::new();
        let _ = writeln!(
            t,
            "{} simulated hand-held streams of {} samples (field 500 counts, noise {}; {} seeds of each coverage); \
             stopping rule: {} refits in a row accept with a prediction ≤ {} × {}, a refit every {} samples, \
             {} samples kept",
            runs.len(),
            crate::stopping::STREAM_SAMPLES,
            o.noise,
            o.seeds,
            o.settle_refits,
            o.settle_margin,
            pct(o.max_error),
            o.refit_every,
            o.capacity,
        );
        let _ = writeln!(t);
        let _ = writeln!(
            t,
            "{:<28} {:>8} {:>14} {:>8}   median samples to the stop (walk / full)",
            "rule", "stopped", "ε > limit", "worst ε"
        );
        let n = |m: Option<u64>| m.map_or("-".to_string(), |m| m.to_string());
        for (name, s) in &self.rules {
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
        if let Some(x) = self.speedup {
            let _ = writeln!(
                t,
                "\nmagfit stops {x:.1}× sooner than MotionCal's rule (median over the streams both stop on)"
            );
        }
        let _ = writeln!(
            t,
            "\nper coverage: stopped (magfit live / MotionCal), median ε at the stop, median ε at the end"
        );
        for c in crate::stopping::STREAM_COVERAGES {
            let these: Vec<&StreamRun> = runs.iter().filter(|r| r.coverage == c).collect();
            let median = |mut v: Vec<f64>| {
                v.sort_by(f64::total_cmp);
                if v.is_empty() {
                    "-".to_string()
                } else {
                    pct(v[v.len() / 2])
                }
            };
            let stopped =
                |f: &dyn Fn(&StreamRun) -> Option<Stop>| these.iter().filter(|r| f(r).is_some()).count();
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
}
