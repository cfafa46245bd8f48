//! Peak memory after each part of `magfit fit`'s work on one file, for profiling:
//! `cargo run --release -p magfit-cli --example memory_phases -- FILE` (Linux: VmHWM).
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
    let samples = magfit_cli::input::read(&file, None).expect("readable").points;
    eprintln!("read      {} kB", peak());
    let robust =
        magfit::fit::robust::fit_robust(&samples, &Default::default(), &Default::default()).expect("fits");
    eprintln!("robust    {} kB", peak());
    // As `magfit fit` does: the readings handed over, the inliers gathered in place.
    let j = magfit::judge::judge_robust_owned(samples, Ok(robust), &Default::default());
    eprintln!("judge     {} kB ({:?})", peak(), j.verdict);
}
