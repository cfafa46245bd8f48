//! A recording that starts and ends with the sensor on a table: the rests must not pull
//! the fit, and a rest on a weaker field must be found and widen the prediction.

use magfit::judge::Judgement;
use magfit::nalgebra::{Matrix3, Vector3};
use magfit::pipeline::{calibrate, calibrate_timed, Options};
use magfit::{vector_error, Distortion};
use magfit_lab::sim::{Coverage, Random, Simulation};

const RATE: f64 = 50.0;

/// A hand turning the sensor for 60 s at 50 Hz, between two 30 s rests on a table whose
/// field is `table` times the room's; readings, times, the truth, and the rests' rows.
/// Readings, times, the truth, the rests' rows.
type Recording = (Vec<Vector3<f64>>, Vec<f64>, Distortion, [(usize, usize); 2]);

fn recording(table: f64, seed: u64) -> Recording {
    let mut s = Simulation::new(Coverage::Walk, 3000, seed);
    s.noise = 0.005 * s.field;
    s.parts.offset = Vector3::new(0.2, -0.1, 0.15) * s.field;
    s.parts.soft_iron = Matrix3::new(1.05, 0.02, 0.0, 0.02, 0.97, -0.01, 0.0, -0.01, 1.0);
    let turned = s.run();
    let truth = turned.distortion;
    let mut rng = Random::new(seed + 100);
    let rest = |rng: &mut Random, u: Vector3<f64>| -> Vec<Vector3<f64>> {
        (0..1500)
            .map(|_| {
                let noise = Vector3::new(rng.normal(), rng.normal(), rng.normal()) * s.noise;
                truth.field * table * (truth.w * u) + truth.offset + noise
            })
            .collect()
    };
    let first = turned.directions[0];
    let last = *turned.directions.last().unwrap();
    let mut samples = rest(&mut rng, first);
    samples.extend(&turned.samples);
    samples.extend(rest(&mut rng, last));
    let times = (0..samples.len()).map(|i| i as f64 / RATE).collect();
    (samples, times, truth, [(0, 1500), (4500, 6000)])
}

/// ε of the judgement's calibration; infinite when none could be fitted.
fn error(j: &Judgement, truth: &Distortion) -> f64 {
    j.fit.as_ref().map_or(f64::INFINITY, |f| vector_error(&f.calibration, truth))
}

#[test]
fn rests_on_a_weaker_field_are_thinned_found_and_widen_the_prediction() {
    for seed in [1, 2, 3] {
        let (samples, times, truth, rows) = recording(0.95, seed);
        let blind = calibrate(samples.clone(), &Options::default()).judgement;
        let timed = calibrate_timed(samples, &times, &Options::default()).judgement;
        let rests = timed.rests.as_ref().expect("rests found");
        assert_eq!(rests.rests, 2, "seed {seed}: {rests:?}");
        // Each rest found to within a second of where it is (the turning starts slowly).
        assert!(rests.samples >= 2 * 1500 - 100 && rests.samples <= 2 * 1500 + 100, "seed {seed}: {rests:?}");
        let step = rests.largest.expect("a step");
        assert!(rows.iter().any(|&(a, b)| step.start < b && step.end > a), "seed {seed}: {step:?}");
        assert!((step.field_step + 0.05).abs() < 0.01, "seed {seed}: {step:?}");
        assert_eq!(rests.margin, Some(magfit::rests::SITE_MARGIN));
        assert!(
            timed.reasons.iter().any(|r| r.contains("weaker than where it was turned")),
            "{:?}",
            timed.reasons
        );
        // Thinned, the rests no longer pull the fit (unthinned, they pull it or leave too
        // little of a shell to fit at all).
        let (e_blind, e_timed) = (error(&blind, &truth), error(&timed, &truth));
        assert!(e_blind > 0.01, "seed {seed}: unthinned {e_blind}");
        assert!(e_timed < 0.4 * e_blind && e_timed < 0.01, "seed {seed}: {e_timed} against {e_blind}");
    }
}

#[test]
fn rests_on_the_same_field_are_thinned_without_a_margin() {
    let (samples, times, truth, _) = recording(1.0, 4);
    let timed = calibrate_timed(samples, &times, &Options::default()).judgement;
    let rests = timed.rests.as_ref().expect("rests found");
    assert_eq!(rests.margin, None, "{rests:?}");
    assert!(rests.largest.unwrap().field_step.abs() < 0.005, "{rests:?}");
    assert!(rests.left_out > 2800, "{rests:?}");
    assert!(timed.reasons.iter().any(|r| r.contains("lay still 2 times")), "{:?}", timed.reasons);
    assert!(error(&timed, &truth) < 0.01);
}

#[test]
fn a_recording_without_rests_is_calibrated_as_without_times() {
    let s = Simulation::new(Coverage::Walk, 3000, 5).run();
    let times: Vec<f64> = (0..s.samples.len()).map(|i| i as f64 / RATE).collect();
    let timed = calibrate_timed(s.samples.clone(), &times, &Options::default());
    let plain = calibrate(s.samples, &Options::default());
    assert_eq!(timed.judgement.rests, None);
    assert_eq!(timed, plain);
}

#[test]
fn times_that_do_not_fit_find_no_rests() {
    let (samples, mut times, _, _) = recording(0.95, 6);
    times.pop();
    assert!(magfit::rests::find(&times, &samples).is_empty());
    times.push(f64::NAN);
    assert!(magfit::rests::find(&times, &samples).is_empty());
}

/// Readings whose order says nothing (a shuffled file, readings gathered from many
/// recordings with a made-up clock): successive differences as large as the motion make
/// every window look still by the noise test alone; the direction's bound finds no rest,
/// and every sample is fitted as without times. The real rests of the bundled BROAD trials
/// are found as by the noise test alone.
#[test]
fn shuffled_readings_with_a_time_column_have_no_rests_and_real_rests_are_kept() {
    let s = Simulation::new(Coverage::Walk, 3000, 7).run();
    let mut samples = s.samples.clone();
    let mut rng = Random::new(3);
    for i in (1..samples.len()).rev() {
        let j = ((rng.uniform() * (i + 1) as f64) as usize).min(i);
        samples.swap(i, j);
    }
    let times: Vec<f64> = (0..samples.len()).map(|i| i as f64 / 100.0).collect();
    // The noise test alone calls the whole 30 s a rest.
    let loose = magfit::rests::find_within(&times, &samples, f64::INFINITY);
    assert_eq!(loose.iter().map(|r| r.end - r.start).sum::<usize>(), 3000, "{loose:?}");
    assert!(magfit::rests::find(&times, &samples).is_empty());
    let timed = calibrate_timed(samples.clone(), &times, &Options::default());
    assert_eq!(timed.judgement.rests, None);
    assert_eq!(timed, calibrate(samples, &Options::default()));
    for (file, rests) in [("broad_30_stationary_magnet_C/mag.csv", 4), ("broad_02_orientation/trial.csv", 0)]
    {
        let path = format!("{}/../../tests/data/real/{file}", env!("CARGO_MANIFEST_DIR"));
        let text = std::fs::read_to_string(&path).unwrap();
        let (mut times, mut readings) = (Vec::new(), Vec::new());
        for line in text.lines().skip(1) {
            let v: Vec<f64> = line.split(',').take(4).map(|c| c.parse().unwrap()).collect();
            times.push(v[0]);
            readings.push(Vector3::new(v[1], v[2], v[3]));
        }
        let found = magfit::rests::find(&times, &readings);
        assert_eq!(found, magfit::rests::find_within(&times, &readings, f64::INFINITY), "{file}");
        assert!(found.len() >= rests, "{file}: {found:?}");
    }
}
