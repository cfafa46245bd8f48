//! Real sets with one or two axes clipped at a percentile of their readings, as a sensor
//! whose range is too small clips them: whether magfit names the saturation, and each
//! accepted fit against the fit of the unclipped set (ε, the full-sphere vector error) and
//! its own prediction.
//!
//! `cargo run --release -p magfit-lab --example clipped_sets -- FILE …` (the bundled real
//! sets; columns chosen by the reader, as `magfit fit` chooses them).
use magfit::faults::FaultKind;
use magfit::nalgebra::Vector3;
use magfit::pipeline::{calibrate, Options};

fn main() {
    let (mut accepted, mut over, mut within, mut named, mut cases) = (0, 0, 0, 0, 0);
    for file in std::env::args().skip(1) {
        let samples = match magfit_io::input::read(&file, None) {
            Ok(s) => s.points,
            Err(e) => {
                eprintln!("{file}: {e}");
                continue;
            }
        };
        let whole = calibrate(samples.clone(), &Options::default()).judgement;
        let Some(reference) = whole.fit.as_ref().ok().map(|f| f.calibration) else { continue };
        let truth = magfit::Distortion {
            field: reference.field,
            w: reference.matrix.try_inverse().expect("a calibration's matrix is invertible"),
            offset: reference.offset,
        };
        let name = file.rsplit('/').nth(1).unwrap_or(&file).to_string();
        for axes in [&[0usize][..], &[1], &[2], &[0, 2]] {
            for percentile in [80.0, 90.0, 95.0, 99.0] {
                let mut clipped: Vec<Vector3<f64>> = samples.clone();
                for &a in axes {
                    let mut v: Vec<f64> = samples.iter().map(|s| s[a]).collect();
                    v.sort_by(f64::total_cmp);
                    let limit = v[((v.len() - 1) as f64 * percentile / 100.0) as usize];
                    clipped.iter_mut().for_each(|s| s[a] = s[a].min(limit));
                }
                let j = calibrate(clipped, &Options::default()).judgement;
                cases += 1;
                let saturated: Vec<usize> = j
                    .outliers
                    .iter()
                    .flat_map(|o| &o.faults)
                    .filter(|f| f.kind == FaultKind::Saturated)
                    .filter_map(|f| f.axis)
                    .collect();
                let found = axes.iter().all(|a| saturated.contains(a));
                named += usize::from(found);
                let eps = j.fit.as_ref().ok().map(|f| magfit::vector_error(&f.calibration, &truth));
                let accept = j.verdict == magfit::judge::Verdict::Accept;
                let predicted = j.predicted_error.unwrap_or(f64::NAN);
                if accept {
                    accepted += 1;
                    let e = eps.unwrap_or(f64::NAN);
                    over += usize::from(e > 0.01);
                    within += usize::from(e <= predicted);
                }
                let axes_name: String = axes.iter().map(|&a| ["x", "y", "z"][a]).collect();
                println!(
                    "{name:32} {axes_name:2} p{percentile:<3} named {:5} {:6} ε {:6.2} % predicted {:6.2} %",
                    found,
                    if accept { "ACCEPT" } else { "reject" },
                    eps.map_or(f64::NAN, |e| e * 100.0),
                    predicted * 100.0
                );
            }
        }
    }
    println!(
        "{cases} cases: saturation named in {named}; {accepted} accepted, {over} of them more than 1 % off the unclipped fit, {within} within their prediction"
    );
}
