//! Criterion benchmarks of the core: every fit, closed form and refined, at N = 200, 3000
//! and 100 000; the robust fit beside the plain one at 200, 3000 and 1 000 000; each
//! judgement piece at N = 200; a whole windowed judgement; the streaming calibrator; one
//! 200-sample window judged blind and with its gyroscope.
//!
//! Run with `cargo bench -p magfit` (or `cargo bench` for everything).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use magfit::judge::{coverage, fisher, hull, indices, judge, rules, JudgeOptions};
use magfit::nalgebra::{Matrix3, Vector3};
use magfit::{fit, FitOptions, Model};
use magfit_lab::sim::{random_distortion, Coverage, Random, Simulation};
use std::hint::black_box;
use std::time::Duration;

fn samples(n: usize, coverage: Coverage) -> Vec<Vector3<f64>> {
    let mut s = Simulation::new(coverage, n, 42);
    s.parts = random_distortion(&mut Random::new(7), s.field);
    s.noise = 0.01 * s.field;
    s.run().samples
}

/// Full coverage with per-axis gains, which every model can fit.
fn axis_samples(n: usize) -> Vec<Vector3<f64>> {
    let mut s = Simulation::new(Coverage::Full, n, 42);
    s.parts.soft_iron = Matrix3::from_diagonal(&Vector3::new(1.1, 0.9, 1.02));
    s.parts.offset = Vector3::new(20.0, -12.0, 7.0);
    s.noise = 0.01 * s.field;
    s.run().samples
}

fn fits(c: &mut Criterion) {
    let mut group = c.benchmark_group("fit");
    for n in [200usize, 3000, 100_000] {
        let data = axis_samples(n);
        group.throughput(Throughput::Elements(n as u64));
        for model in [Model::Sphere, Model::Axis, Model::Ellipsoid] {
            for refine in [false, true] {
                let name = format!("{}/{}", model.name(), if refine { "refined" } else { "closed" });
                let options = FitOptions { model, refine, ..FitOptions::default() };
                group.bench_with_input(BenchmarkId::new(name, n), &data, |b, d| {
                    b.iter(|| fit(black_box(d), &options).unwrap())
                });
            }
        }
    }
    group.finish();
}

/// The robust fit beside the plain one on the same walk, clean and with 5 % spikes.
fn robust(c: &mut Criterion) {
    use magfit::fit::robust::{fit_robust, RobustOptions};
    use magfit_lab::sim::Faults;
    let mut group = c.benchmark_group("robust");
    for n in [200usize, 3000, 1_000_000] {
        let clean = samples(n, Coverage::Walk);
        let mut dirty = clean.clone();
        let mut sim = Simulation::new(Coverage::Walk, n, 42);
        sim.parts = random_distortion(&mut Random::new(7), sim.field);
        Faults { outliers: 0.05, ..Faults::default() }.apply(
            &mut dirty,
            &sim.parts.distortion(sim.field),
            &mut Random::new(3),
        );
        group.throughput(Throughput::Elements(n as u64));
        if n >= 1_000_000 {
            group.sample_size(10);
        }
        for (name, data) in [("clean", &clean), ("spikes_5pc", &dirty)] {
            group.bench_with_input(BenchmarkId::new(format!("plain/{name}"), n), data, |b, d| {
                b.iter(|| fit(black_box(d), &FitOptions::default()))
            });
            group.bench_with_input(BenchmarkId::new(format!("robust/{name}"), n), data, |b, d| {
                b.iter(|| fit_robust(black_box(d), &FitOptions::default(), &RobustOptions::default()))
            });
        }
    }
    group.finish();
}

fn judgement(c: &mut Criterion) {
    let data = samples(200, Coverage::Walk);
    let result = fit(&data, &FitOptions::default()).unwrap();
    let cal = result.calibration;
    let mut group = c.benchmark_group("judge/200");
    group.bench_function("indices_x_y", |b| {
        b.iter(|| (indices::empty_bins(black_box(&data), &cal.offset), indices::axis_span(black_box(&data))))
    });
    group.bench_function("hull", |b| b.iter(|| hull::hull_volume(black_box(&data))));
    let system = rules::paper_system();
    group.bench_function("fuzzy_inference", |b| {
        b.iter(|| rules::fuzzy_error(&system, &rules::OUTPUTS, black_box([0.8, 0.7, 0.4])))
    });
    group.bench_function("information_prediction", |b| {
        b.iter(|| fisher::predicted_error(black_box(&data), &cal))
    });
    let directions: Vec<_> = data.iter().map(|h| cal.apply(h)).collect();
    group.bench_function("coverage", |b| b.iter(|| coverage::coverage(black_box(&directions))));
    group.bench_function("fit_refine_and_judge", |b| {
        b.iter(|| judge(black_box(&data), fit(&data, &FitOptions::default()), &JudgeOptions::default()))
    });
    group.finish();

    let long = samples(3000, Coverage::Walk);
    // As `magfit judge --window 200 --keep-outliers` computes it: the whole, then each window.
    let options = magfit::Options { robust: false, window: Some(200), ..magfit::Options::default() };
    c.bench_function("calibrate/windows_200_of_3000", |b| {
        b.iter(|| magfit::calibrate(black_box(long.clone()), &options))
    });
}

/// The streaming calibrator: a push that does not refit, and a refit of a full store
/// beside the batch judgement of the same samples.
fn streaming(c: &mut Criterion) {
    use magfit::stream::{Stream, StreamOptions};
    let data = samples(20_000, Coverage::Walk);
    let mut group = c.benchmark_group("stream");
    let mut stream = Stream::new(StreamOptions { refit_every: 0, ..StreamOptions::default() });
    for h in &data {
        stream.push(*h);
    }
    stream.refit();
    let mut k = 0;
    group.bench_function("push", |b| {
        b.iter(|| {
            k = (k + 1) % data.len();
            black_box(stream.push(black_box(data[k])))
        })
    });
    let kept = stream.kept_in_order();
    group.bench_function(BenchmarkId::new("refit", kept.len()), |b| {
        b.iter(|| black_box(stream.refit().is_some()))
    });
    group.bench_function(BenchmarkId::new("batch_judge", kept.len()), |b| {
        b.iter(|| judge(black_box(&kept), fit(&kept, &FitOptions::default()), &JudgeOptions::default()))
    });
    group.finish();
}

/// One 200-sample window (3.5 s at 57 Hz) of a sensor turned about changing axes, judged
/// as the blind pipeline does (fit, information-matrix prediction) and with its gyroscope
/// (the aided fit with its lag search, and its covariance prediction).
fn gyro_window(c: &mut Criterion) {
    use magfit::nalgebra::UnitQuaternion;
    let dt = 1.0 / 57.0;
    let times: Vec<f64> = (0..200).map(|i| i as f64 * dt).collect();
    let rates: Vec<Vector3<f64>> = times
        .iter()
        .map(|&t| Vector3::new((1.3 * t).sin() + 0.4, (0.9 * t).cos(), 0.8 * (0.6 * t).sin()) * 2.0)
        .collect();
    let turned = magfit::fit::gyro::integrate(&times, &rates, &Vector3::zeros());
    let (soft, offset, h) = (
        Matrix3::new(1.08, 0.03, 0.0, 0.03, 0.95, 0.02, 0.0, 0.02, 1.0),
        Vector3::new(4.0, -3.0, 6.0),
        Vector3::new(18.0, 0.0, -42.0),
    );
    let readings: Vec<Vector3<f64>> = turned
        .iter()
        .enumerate()
        .map(|(i, q): (usize, &UnitQuaternion<f64>)| {
            offset + soft * (q.inverse() * h) + Vector3::repeat(0.3 * (((i * 7919) % 13) as f64 - 6.0) / 6.0)
        })
        .collect();
    let options = magfit::Options { robust: false, ..magfit::Options::default() };
    let mut group = c.benchmark_group("window_200");
    group.bench_function("blind", |b| b.iter(|| magfit::calibrate(black_box(readings.clone()), &options)));
    let gyro = magfit::pipeline::Gyro { times: &times, rates: &rates, options: Default::default() };
    group.bench_function("with_gyroscope", |b| {
        b.iter(|| magfit::pipeline::calibrate_gyro(black_box(readings.clone()), &gyro, &options))
    });
    // As a window of `judge --window --gyro` is judged: with the whole's lag.
    let known = magfit::fit::gyro::GyroOptions { lag: Some(0.0), ..Default::default() };
    let gyro = magfit::pipeline::Gyro { options: known, ..gyro };
    group.bench_function("with_gyroscope_lag_given", |b| {
        b.iter(|| magfit::pipeline::calibrate_gyro(black_box(readings.clone()), &gyro, &options))
    });
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).measurement_time(Duration::from_secs(2)).warm_up_time(Duration::from_millis(500));
    targets = fits, robust, judgement, streaming, gyro_window
}
criterion_main!(benches);
