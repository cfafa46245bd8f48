use crate::args::TuneArgs;
use crate::error::CliError;
use magfit::judge::JudgeOptions;
use magfit_lab::evaluate::{score, simulated_windows, tune};
use rayon::prelude::*;
use std::fmt::Write;

pub fn run(args: &TuneArgs) -> Result<String, CliError> {
    if args.windows < 100 {
        return Err(CliError::input("--windows", None, "must be at least 100".into()));
    }
    let options = JudgeOptions::default();
    let windows = simulated_windows(args.windows, args.seed);
    let bar = crate::terminal::progress(windows.len() as u64, "windows");
    let scored: Vec<_> = windows
        .par_iter()
        .map(|w| {
            bar.inc(1);
            score(w, &options)
        })
        .collect();
    bar.finish_and_clear();
    let t = tune(&scored);
    let mut s = String::new();
    let _ = writeln!(s, "// Tuned by `magfit tune-fuzzy --windows {} --seed {}`:", args.windows, args.seed);
    let _ = writeln!(s, "// RMS of log10(fuzzy_error / actual ε) on these windows: {:.3}", t.rms_log_error);
    let bp: Vec<String> =
        t.breakpoints.iter().map(|b| format!("[{:.4}, {:.4}, {:.4}]", b[0], b[1], b[2])).collect();
    let _ = writeln!(s, "pub const BREAKPOINTS: [[f64; 3]; 3] = [{}];", bp.join(", "));
    let _ = writeln!(
        s,
        "pub const OUTPUTS: [f64; 3] = [{:.4}, {:.4}, {:.4}];",
        t.outputs[0], t.outputs[1], t.outputs[2]
    );
    Ok(s)
}
