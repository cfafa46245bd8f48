//! The streaming calibrator: bounded memory, the batch fit of what it keeps, and a
//! verdict that follows the coverage as the sensor turns.

use magfit::judge::{judge, JudgeOptions, Verdict};
use magfit::stream::{Pushed, Stream, StreamOptions};
use magfit::vector_error;
use magfit_lab::sim::{random_distortion, Coverage, Random, Simulation};

fn walk(samples: usize, seed: u64) -> magfit_lab::sim::Simulated {
    let mut s = Simulation::new(Coverage::Walk, samples, seed);
    s.parts = random_distortion(&mut Random::new(seed + 40), 50.0);
    s.noise = 0.25;
    s.run()
}

#[test]
fn memory_does_not_grow_with_the_stream() {
    let out = walk(200_000, 1);
    let mut stream = Stream::new(StreamOptions::default());
    let before = stream.memory();
    let mut refits = 0;
    for (k, h) in out.samples.iter().enumerate() {
        if stream.push(*h) == Pushed::Refitted {
            refits += 1;
        }
        if k % 50_000 == 0 {
            assert_eq!(stream.memory(), before, "after {k} samples");
        }
    }
    assert_eq!(stream.memory(), before);
    assert!(stream.kept().len() <= stream.options().capacity);
    assert_eq!(stream.pushed(), 200_000);
    assert!(refits > 1000, "{refits}");
    // Hours of turning later, the calibration is as good as a batch fit's.
    assert!(stream.accepted());
    assert!(vector_error(&stream.calibration().unwrap(), &out.distortion) < 0.01);
}

#[test]
fn its_calibration_is_the_batch_fit_of_what_it_kept() {
    let out = walk(5000, 2);
    let mut stream =
        Stream::new(StreamOptions { capacity: 400, refit_every: 40, ..StreamOptions::default() });
    for h in &out.samples {
        stream.push(*h);
    }
    let status = stream.refit().unwrap().clone();
    let batch = judge(&stream.kept_in_order(), &JudgeOptions::default());
    assert_eq!(status, batch);
    assert_eq!(stream.calibration(), batch.fit.as_ref().ok().map(|f| f.calibration));
}

#[test]
fn the_verdict_follows_the_turning_and_says_where_to_turn() {
    // First only a cap around +z: rejected, and the way to go is -z.
    let mut cap = Simulation::new(Coverage::Cap(50.0), 1500, 3);
    cap.parts = random_distortion(&mut Random::new(43), 50.0);
    cap.noise = 0.25;
    let cap = cap.run();
    let mut stream = Stream::new(StreamOptions::default());
    for h in &cap.samples {
        stream.push(*h);
    }
    let early = stream.refit().unwrap();
    assert_eq!(early.verdict, Verdict::Reject);
    assert!(early.missing_directions[0].direction.z < -0.5, "{:?}", early.missing_directions[0].direction);
    assert!(stream.progress() < 1.0);
    // Then the rest of the sphere, same sensor: accepted.
    let mut rest = Simulation::new(Coverage::Full, 3000, 4);
    rest.parts = random_distortion(&mut Random::new(43), 50.0);
    rest.noise = 0.25;
    for h in &rest.run().samples {
        stream.push(*h);
    }
    stream.refit();
    assert!(stream.accepted(), "{:?}", stream.status().map(|j| &j.reasons));
    assert_eq!(stream.progress(), 1.0);
    // A board held still fills one cell, not the store.
    let still = stream.kept().len();
    for _ in 0..10_000 {
        stream.push(cap.samples[0]);
    }
    assert!(stream.kept().len() <= still + 3);
    // Non-finite readings are ignored; reset forgets everything.
    assert_eq!(stream.push(magfit::nalgebra::Vector3::new(f64::NAN, 0.0, 0.0)), Pushed::Ignored);
    stream.reset();
    assert!(stream.kept().is_empty() && stream.status().is_none() && stream.pushed() == 0);
}

/// The stopping rule on the 45 simulated hand-held streams of `magfit evaluate --stream`
/// (nine coverages, five seeds; field 500 counts, σ 3): at most 1 in 40 stops above 1 %,
/// none above 1.5 %, fewer than stopping at the first accept, and at least 3× sooner than
/// MotionCal's rule on the streams both stop on. The same on 90 streams of other seeds.
#[test]
fn stopping_when_settled_is_rarely_early_never_far_off_and_soon() {
    use magfit::judge::stopping::{median_speedup, run_stream, stream_cases, summarise};
    for (first, seeds) in [(0, 5), (200, 10)] {
        let runs: Vec<_> = stream_cases(first, seeds)
            .into_iter()
            .map(|(c, s)| run_stream(c, s, StreamOptions::default()))
            .collect();
        let live = summarise(&runs, 0.01, |r| r.settled);
        let first_accept = summarise(&runs, 0.01, |r| r.first_accept);
        let motioncal = summarise(&runs, 0.01, |r| r.motioncal);
        assert!(live.stopped * 2 >= runs.len() * 2 / 5, "{live:?}");
        assert!(live.over * 40 <= live.stopped && live.worst < 0.015, "{live:?}");
        assert!(first_accept.over > live.over, "{first_accept:?} against {live:?}");
        assert!(motioncal.over == 0 && motioncal.stopped < live.stopped, "{motioncal:?}");
        let speedup = median_speedup(&runs).unwrap();
        assert!(speedup >= 3.0, "{speedup}× sooner than MotionCal");
        // Never on data that cannot determine the calibration: yaw only, two circles.
        for r in &runs {
            if matches!(r.coverage, Coverage::Plane | Coverage::Circles(2) | Coverage::Cap(60.0)) {
                assert!(r.settled.is_none(), "{r:?}");
            }
        }
    }
}
