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

fn parsing(c: &mut Criterion) {
    let text = csv(200_000);
    let mut group = c.benchmark_group("parse");
    group.throughput(Throughput::Bytes(text.len() as u64));
    group.bench_function("csv_200k_lines", |b| {
        b.iter(|| magfit_io::input::parse(black_box(text.as_bytes()), "bench".into(), None).unwrap())
    });
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).measurement_time(Duration::from_secs(2)).warm_up_time(Duration::from_millis(500));
    targets = parsing
}
criterion_main!(benches);
