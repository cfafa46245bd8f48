//! Judge one file REPS times, for a profiler to watch (the README's profile of a
//! 200-sample window came from `perf record -g` on this).
//!
//! `cargo run --release -p magfit-cli --example judge_loop -- FILE REPS`

use magfit::judge::{judge, JudgeOptions};
use std::hint::black_box;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (Some(path), Some(reps)) = (args.get(1), args.get(2).and_then(|r| r.parse::<usize>().ok())) else {
        eprintln!("usage: judge_loop FILE REPS");
        std::process::exit(2);
    };
    let samples = match magfit_cli::input::read(path, None) {
        Ok(input) => input.points,
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(2);
        }
    };
    let options = JudgeOptions::default();
    for _ in 0..reps {
        black_box(judge(black_box(&samples), &options));
    }
}
