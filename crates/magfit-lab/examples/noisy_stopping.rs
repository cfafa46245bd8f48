//! Live stopping on noisy streams: magfit's stream calibrator, keeping `CAP`
//! samples, beside MotionCal's rule, on full and walk streams of 3000 samples at σ 0.3,
//! 0.5, 1 and 2 µT (3, 5, 10, 20 counts of a 500-count field), seeds 0–4; with the batch
//! fit of the whole stream for comparison.
//!
//! ```sh
//! cargo run --release -p magfit-lab --example noisy_stopping [CAPACITY] [SEEDS]
//! ```

use magfit::stream::StreamOptions;
use magfit::{fit, vector_error, FitOptions};
use magfit_lab::sim::Coverage;
use magfit_lab::stopping::{run_stream_at, stream_samples_at};

fn main() {
    let capacity: usize = std::env::args().nth(1).map_or(magfit::stream::CAPACITY, |a| a.parse().unwrap());
    let seeds: u64 = std::env::args().nth(2).map_or(5, |a| a.parse().unwrap());
    let options = StreamOptions { capacity, ..StreamOptions::default() };
    // Per σ and coverage: (stops, stops above 1 %, stop sample counts) of magfit and of
    // MotionCal's rule, for the summary.
    let mut summary = Vec::new();
    println!("capacity {capacity}");
    println!("| σ µT | coverage | seed | batch fit ε % | magfit stop (samples, ε %) | MotionCal stop (samples, ε %) |");
    println!("|---|---|---|---|---|---|");
    for noise in [3.0, 5.0, 10.0, 20.0] {
        for coverage in [Coverage::Full, Coverage::Walk] {
            let (mut ours, mut theirs, mut at_theirs) = (Vec::new(), Vec::new(), Vec::new());
            for seed in 0..seeds {
                let (samples, truth) = stream_samples_at(coverage, seed, noise);
                let batch = fit(&samples, &FitOptions::default())
                    .map_or(f64::NAN, |f| vector_error(&f.calibration, &truth));
                let r = run_stream_at(coverage, seed, noise, options);
                ours.extend(r.settled.map(|s| (s.samples, s.error)));
                theirs.extend(r.motioncal.map(|s| (s.samples, s.error)));
                // What magfit's own fit of the same samples would be where MotionCal's rule
                // stopped: whether the data there allow a stop that is never above 1 %.
                at_theirs.extend(r.motioncal.and_then(|s| {
                    let f = fit(&samples[..(s.samples as usize).min(samples.len())], &FitOptions::default())
                        .ok()?;
                    Some(vector_error(&f.calibration, &truth))
                }));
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
            summary.push((noise, coverage, ours, theirs, at_theirs));
        }
    }
    println!();
    println!("| σ µT | coverage | streams | magfit: stops, above 1 %, median samples | MotionCal's rule: stops, above 1 %, median samples | magfit's fit where MotionCal stopped: above 1 %, largest ε % |");
    println!("|---|---|---|---|---|---|");
    let describe = |stops: &[(u64, f64)]| {
        let mut n: Vec<u64> = stops.iter().map(|s| s.0).collect();
        n.sort_unstable();
        let over = stops.iter().filter(|s| s.1 > 0.01).count();
        let median = n.get(n.len() / 2).map_or("—".to_string(), |m| m.to_string());
        format!("{}, {over}, {median}", stops.len())
    };
    for (noise, coverage, ours, theirs, at_theirs) in summary {
        let over = at_theirs.iter().filter(|&&e| e > 0.01).count();
        let largest = at_theirs.iter().copied().fold(0.0, f64::max) * 100.0;
        println!(
            "| {} | {coverage:?} | {seeds} | {} | {} | {over}, {largest:.2} |",
            noise / 10.0,
            describe(&ours),
            describe(&theirs)
        );
    }
}
