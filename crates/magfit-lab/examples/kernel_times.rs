//! In-process kernel times for `bench/compare`: the same kernels as
//! `bench/python/magfit_ref.py time`, timed the same way (after one warm-up call, the
//! best of five batches' mean over REPS calls, as timeit recommends: on a shared
//! machine it is the figure least disturbed by other load). Not a criterion benchmark:
//! its job is one comparable number per kernel.
//!
//! `cargo run --release -p magfit-lab --example kernel_times -- FILE REPS`

use magfit::judge::{fisher, hull, judge, JudgeOptions};
use magfit::{fit, FitOptions};
use std::hint::black_box;
use std::time::Instant;

fn time(reps: usize, mut f: impl FnMut()) -> f64 {
    f();
    (0..5)
        .map(|_| {
            let t0 = Instant::now();
            for _ in 0..reps {
                f();
            }
            t0.elapsed().as_secs_f64() / reps as f64
        })
        .fold(f64::INFINITY, f64::min)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (path, reps) = (&args[1], args[2].parse::<usize>().expect("REPS"));
    let samples = magfit_io::input::read(path, None).expect("readable input").points;
    // The pipeline the Python reference implements: the noise's bias left in. The last
    // kernel is magfit's default, with the correction (`debias.rs`), which it has not.
    let plain = FitOptions { noise_correction: false, ..FitOptions::default() };
    let cal = fit(&samples, &plain).expect("fittable input").calibration;
    let closed = FitOptions { refine: false, ..plain };
    let options = JudgeOptions::default();
    let kernels: [(&str, f64); 6] = [
        (
            "ellipsoid_closed",
            time(reps, || {
                let _ = black_box(fit(black_box(&samples), &closed));
            }),
        ),
        (
            "fit_refined",
            time(reps, || {
                let _ = black_box(fit(black_box(&samples), &plain));
            }),
        ),
        (
            "hull",
            time(reps, || {
                let _ = black_box(hull::hull_volume(black_box(&samples)));
            }),
        ),
        (
            "information_prediction",
            time(reps, || {
                let _ = black_box(fisher::predicted_error(&samples, &cal));
            }),
        ),
        (
            "fit_refine_and_judge",
            time(reps, || {
                let _ = black_box(judge(black_box(&samples), fit(&samples, &plain), &options));
            }),
        ),
        (
            "fit_refine_and_judge_corrected",
            time(reps, || {
                let _ =
                    black_box(judge(black_box(&samples), fit(&samples, &FitOptions::default()), &options));
            }),
        ),
    ];
    let body: Vec<String> = kernels.iter().map(|(k, t)| format!("\"{k}\": {t:e}")).collect();
    println!("{{{}}}", body.join(", "));
}
