//! Criterion benchmarks of the command line's own work: parsing throughput (MB/s) and
//! the windowed judgement on both cores, as `magfit judge --window 200` runs it.
//!
//! Run with `cargo bench -p magfit-cli`.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use magfit::judge::{judge_windows, JudgeOptions};
use magfit::{fit, FitOptions};
use magfit_cli::commands::judge_windows_parallel;
use magfit_lab::sim::{random_distortion, Coverage, Random, Simulation};
use std::fmt::Write;
use std::hint::black_box;
use std::time::Duration;

fn csv(n: usize) -> String {
    let mut s = Simulation::new(Coverage::Walk, n, 3);
    s.parts = random_distortion(&mut Random::new(3), s.field);
    let mut text = String::from("x,y,z\n");
    for h in s.run().samples {
        let _ = writeln!(text, "{:.5},{:.5},{:.5}", h.x, h.y, h.z);
    }
    text
}

fn parsing(c: &mut Criterion) {
    let text = csv(200_000);
    let mut group = c.benchmark_group("parse");
    group.throughput(Throughput::Bytes(text.len() as u64));
    group.bench_function("csv_200k_lines", |b| {
        b.iter(|| magfit_cli::input::parse(black_box(text.as_bytes()), "bench".into(), None).unwrap())
    });
    group.finish();
}

fn windows(c: &mut Criterion) {
    let mut s = Simulation::new(Coverage::Walk, 3000, 5);
    s.parts = random_distortion(&mut Random::new(5), s.field);
    let samples = s.run().samples;
    let reference = fit(&samples, &FitOptions::default()).unwrap().calibration;
    let options = JudgeOptions::default();
    // Both on the same windows, so that the pair shows what the second core gives.
    let mut group = c.benchmark_group("judge_windows/200_of_3000");
    group.bench_function("one_core", |b| {
        b.iter(|| judge_windows(black_box(&samples), 200, Some(&reference), &options))
    });
    group.bench_function("all_cores", |b| {
        b.iter(|| judge_windows_parallel(black_box(&samples), None, 200, Some(&reference), &options))
    });
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).measurement_time(Duration::from_secs(2)).warm_up_time(Duration::from_millis(500));
    targets = parsing, windows
}
criterion_main!(benches);
