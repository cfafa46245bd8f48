//! Peak memory after each part of `magfit fit`'s work on one file, for profiling:
//! `cargo run --release -p magfit-lab --example memory_phases -- FILE` (Linux: VmHWM).
fn peak() -> String {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM"))
                .map(|l| l.split_whitespace().nth(1).unwrap_or("?").to_string())
        })
        .unwrap_or_else(|| "?".into())
}

fn main() {
    let file = std::env::args().nth(1).expect("a file");
    eprintln!("start     {} kB", peak());
    let samples = magfit_io::input::read(&file, None).expect("readable").points;
    eprintln!("read      {} kB", peak());
    // As `magfit fit` does: the readings handed over, the inliers gathered in place.
    let j = magfit::calibrate(samples, &Default::default()).judgement;
    eprintln!("calibrate {} kB ({:?})", peak(), j.verdict);
}
