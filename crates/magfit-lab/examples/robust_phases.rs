//! Times the robust fit's parts on one file, for profiling: `cargo run --release -p
//! magfit-lab --example robust_phases -- FILE`.
use std::time::Instant;

fn main() {
    let file = std::env::args().nth(1).expect("a file");
    let t = Instant::now();
    let samples = magfit_io::input::read(&file, None).expect("readable").points;
    eprintln!("read      {:.3} s", t.elapsed().as_secs_f64());
    let t = Instant::now();
    let (found, _) = magfit::faults::glitches(&samples);
    eprintln!("glitches  {:.3} s ({} kinds)", t.elapsed().as_secs_f64(), found.len());
    let t = Instant::now();
    let plain = magfit::fit(&samples, &Default::default()).expect("fits");
    eprintln!("fit       {:.3} s", t.elapsed().as_secs_f64());
    let t = Instant::now();
    let robust =
        magfit::fit::robust::fit_robust(&samples, &Default::default(), &Default::default()).expect("fits");
    eprintln!("robust    {:.3} s ({} dropped)", t.elapsed().as_secs_f64(), robust.dropped());
    let t = Instant::now();
    let j = magfit::judge::judge(&samples, Ok(plain), &Default::default());
    eprintln!("judge     {:.3} s {:?}", t.elapsed().as_secs_f64(), j.verdict);
    let t = Instant::now();
    let j = magfit::calibrate(samples, &Default::default()).judgement;
    eprintln!(
        "calibrate {:.3} s {:?} (the robust fit again, and its judgement)",
        t.elapsed().as_secs_f64(),
        j.verdict
    );
}
