//! Judge one file REPS times, for a profiler to watch (the README's profile of a
//! 200-sample window came from `perf record -g` on this).
//!
//! `cargo run --release -p magfit-lab --example judge_loop -- FILE REPS`

use magfit::Options;
use std::hint::black_box;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (Some(path), Some(reps)) = (args.get(1), args.get(2).and_then(|r| r.parse::<usize>().ok())) else {
        eprintln!("usage: judge_loop FILE REPS");
        std::process::exit(2);
    };
    let samples = match magfit_io::input::read(path, None) {
        Ok(input) => input.points,
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(2);
        }
    };
    // The judgement of every sample, as `magfit judge --keep-outliers` makes it.
    let options = Options { robust: false, ..Options::default() };
    for _ in 0..reps {
        black_box(magfit::calibrate(black_box(samples.clone()), &options));
    }
}
