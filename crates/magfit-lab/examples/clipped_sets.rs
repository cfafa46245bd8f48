//! Real sets with one or two axes clipped at a percentile of their readings, as a sensor
//! whose range is too small clips them: whether magfit names the saturation, and each
//! accepted fit against the fit of the unclipped set (ε, the full-sphere vector error) and
//! its own prediction.
//!
//! `cargo run --release -p magfit-lab --example clipped_sets -- FILE …` (the bundled real
//! sets; columns chosen by the reader, as `magfit fit` chooses them).
//!
//! With `rebuilt:σx,σy,σz` first, each set is rebuilt with a known truth before it is
//! clipped: its readings projected onto its own fitted ellipsoid (its directions and
//! its distortion kept), then Gaussian noise of those σ (input units) added per axis. The
//! unclipped fit is then itself measured against the truth, and so is every clipped one:
//! where the unclipped fit of a noisy set is biased, "within 1 % of the unclipped fit"
//! measures that bias as much as the clip.
use magfit::faults::FaultKind;
use magfit::nalgebra::Vector3;
use magfit::pipeline::{calibrate, Options};

fn main() {
    let (mut accepted, mut over, mut within, mut named, mut cases) = (0, 0, 0, 0, 0);
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let rebuilt: Option<Vec<f64>> = args
        .first()
        .and_then(|a| a.strip_prefix("rebuilt:"))
        .map(|sigma| sigma.split(',').map(|v| v.parse().expect("rebuilt:σx,σy,σz in input units")).collect());
    if rebuilt.is_some() {
        args.remove(0);
    }
    for file in args {
        let samples = match magfit_io::input::read(&file, None) {
            Ok(s) => s.points,
            Err(e) => {
                eprintln!("{file}: {e}");
                continue;
            }
        };
        let mut whole = calibrate(samples.clone(), &Options::default()).judgement;
        let Some(reference) = whole.fit.as_ref().ok().map(|f| f.calibration) else { continue };
        let samples = match &rebuilt {
            None => samples,
            Some(sigma) => {
                let mut rng = magfit_lab::sim::Random::new(1);
                let w = reference.matrix.try_inverse().expect("a calibration's matrix is invertible");
                let rebuilt: Vec<Vector3<f64>> = samples
                    .iter()
                    .map(|h| {
                        let c = reference.apply(h);
                        let noise = Vector3::from_fn(|k, _| sigma[k] * rng.normal());
                        w * (c * (reference.field / c.norm())) + reference.offset + noise
                    })
                    .collect();
                whole = calibrate(rebuilt.clone(), &Options::default()).judgement;
                rebuilt
            }
        };
        let truth = magfit::Distortion {
            field: reference.field,
            w: reference.matrix.try_inverse().expect("a calibration's matrix is invertible"),
            offset: reference.offset,
        };
        // The set's folder, or the file's own name when the folder holds several sets.
        let mut parts = file.rsplit('/');
        let (stem, folder) = (parts.next().unwrap_or(&file), parts.next().unwrap_or(""));
        let name = if folder == "broad" || folder.is_empty() { stem } else { folder };
        let name = name.trim_end_matches(".csv").to_string();
        let unclipped = match (&rebuilt, whole.fit.as_ref()) {
            (Some(_), Ok(f)) => {
                format!(", {:.2} % off the truth", magfit::vector_error(&f.calibration, &truth) * 100.0)
            }
            _ => String::new(),
        };
        println!(
            "{name}: unclipped {:?}{unclipped}, predicted {:.2} %, noise σ {:?}",
            whole.verdict,
            whole.predicted_error.unwrap_or(f64::NAN) * 100.0,
            whole
                .fit
                .as_ref()
                .ok()
                .and_then(|f| f.noise)
                .map(|n| n.sigma_axes.map(|s| (s * 1000.0).round() / 1000.0))
        );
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
                // The clip's extrapolation (`judge::clip`), its part of the prediction.
                let (moved, extrapolated) = j.clip.map_or((f64::NAN, f64::NAN), |c| (c.moved, c.error));
                println!(
                    "{name:32} {axes_name:2} p{percentile:<3} named {:5} {:6} ε {:6.2} % predicted {:6.2} % (clip: moved {:5.2} %, extrapolated {:5.2} %)",
                    found,
                    if accept { "ACCEPT" } else { "reject" },
                    eps.map_or(f64::NAN, |e| e * 100.0),
                    predicted * 100.0,
                    moved * 100.0,
                    extrapolated * 100.0
                );
            }
        }
    }
    println!(
        "{cases} cases: saturation named in {named}; {accepted} accepted, {over} of them more than 1 % off the {}, {within} within their prediction",
        if rebuilt.is_some() { "truth" } else { "unclipped fit" }
    );
}
