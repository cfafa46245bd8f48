//! Live stopping on noisy streams: magfit's stream calibrator, keeping `CAP`
//! samples, beside MotionCal's rule, on full and walk streams of 3000 samples at σ 0.3,
//! 0.5, 1 and 2 µT (3, 5, 10, 20 counts of a 500-count field), seeds 0–4; with the batch
//! fit of the whole stream for comparison.
//!
//! ```sh
//! cargo run --release -p magfit-lab --example noisy_stopping [CAPACITY]
//! ```

use magfit::stream::StreamOptions;
use magfit::{fit, vector_error, FitOptions};
use magfit_lab::sim::Coverage;
use magfit_lab::stopping::{run_stream_at, stream_samples_at};

fn main() {
    let capacity: usize = std::env::args().nth(1).map_or(magfit::stream::CAPACITY, |a| a.parse().unwrap());
    let options = StreamOptions { capacity, ..StreamOptions::default() };
    println!("capacity {capacity}");
    println!("| σ µT | coverage | seed | batch fit ε % | magfit stop (samples, ε %) | MotionCal stop (samples, ε %) |");
    println!("|---|---|---|---|---|---|");
    for noise in [3.0, 5.0, 10.0, 20.0] {
        for coverage in [Coverage::Full, Coverage::Walk] {
            for seed in 0..5 {
                let (samples, truth) = stream_samples_at(coverage, seed, noise);
                let batch = fit(&samples, &FitOptions::default())
                    .map_or(f64::NAN, |f| vector_error(&f.calibration, &truth));
                let r = run_stream_at(coverage, seed, noise, options);
                let stop = |s: Option<magfit_lab::stopping::Stop>| {
                    s.map_or("—".to_string(), |s| format!("{}, {:.2}", s.samples, s.error * 100.0))
                };
                println!(
                    "| {} | {coverage:?} | {seed} | {:.2} | {} | {} |",
                    noise / 10.0,
                    batch * 100.0,
                    stop(r.settled),
                    stop(r.motioncal)
                );
            }
        }
    }
}
