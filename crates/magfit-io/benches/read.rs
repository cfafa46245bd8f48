//! Criterion benchmarks of reading sample files: parsing throughput (MB/s).
//!
//! Run with `cargo bench -p magfit-io`.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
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

/// The same readings in another shape: each line of `csv` (after its header) rewritten.
fn reshaped(csv: &str, line: impl Fn(&str, &str, &str) -> String) -> String {
    csv.lines()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            line(f[0], f[1], f[2]) + "\n"
        })
        .collect()
}

fn parsing(c: &mut Criterion) {
    let text = csv(200_000);
    let shapes = [
        ("csv_200k_lines", text.clone()),
        ("labelled_200k_lines", reshaped(&text, |x, y, z| format!("Mx: {x} My: {y} Mz: {z}"))),
        ("json_200k_lines", reshaped(&text, |x, y, z| format!("{{\"mx\": {x}, \"my\": {y}, \"mz\": {z}}}"))),
        ("motioncal_200k_lines", reshaped(&text, |x, y, z| format!("Uni:0,0,9.8,0,0,0,{x},{y},{z}"))),
    ];
    let mut group = c.benchmark_group("parse");
    for (name, text) in &shapes {
        group.throughput(Throughput::Bytes(text.len() as u64));
        group.bench_function(*name, |b| {
            b.iter(|| magfit_io::input::parse(black_box(text.as_bytes()), "bench".into(), None).unwrap())
        });
    }
    group.finish();
}

/// The readers of flight logs: 200 000 readings of two magnetometers (100 000 each) in
/// each kind of log, read to their table.
fn logs(c: &mut Criterion) {
    use magfit::nalgebra::Vector3;
    use magfit_io::logs::{table, Kind};
    use magfit_lab::logs::{dataflash, mcap_bag, ros1_bag, ulog, Vehicle};
    let mut s = Simulation::new(Coverage::Walk, 200_000, 3);
    s.parts = random_distortion(&mut Random::new(3), s.field);
    let all = s.run().samples;
    let half = |k: usize, scale: f64| -> Vec<Vector3<f64>> {
        all.iter().skip(k).step_by(2).map(|h| h * scale).collect()
    };
    let vehicle = Vehicle::EXAMPLE;
    // The simulator's field is 1: gauss for PX4 (×0.5), milligauss for ArduPilot (×500),
    // tesla for ROS (×5e-5).
    let logs = [
        ("ulog_200k", Kind::Ulog, ulog(&[(1, half(0, 0.5)), (2, half(1, 0.5))])),
        (
            "dataflash_200k",
            Kind::DataFlash,
            dataflash(&[(&vehicle, half(0, 500.0)), (&vehicle, half(1, 500.0))], false).binary(),
        ),
        (
            "rosbag_200k",
            Kind::RosBag,
            ros1_bag(&[("/a", half(0, 5e-5)), ("/b", half(1, 5e-5))], "none", true),
        ),
        ("mcap_200k", Kind::Mcap, mcap_bag(&[("/a", half(0, 5e-5)), ("/b", half(1, 5e-5))], None)),
    ];
    let mut group = c.benchmark_group("logs");
    for (name, kind, bytes) in &logs {
        group.throughput(Throughput::Bytes(bytes.len() as u64));
        group.bench_function(*name, |b| b.iter(|| table(black_box(bytes), *kind, "bench").unwrap()));
    }
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).measurement_time(Duration::from_secs(2)).warm_up_time(Duration::from_millis(500));
    targets = parsing, logs
}
criterion_main!(benches);
