//! The streaming calibrator: bounded memory, the batch fit of what it keeps, and a
//! verdict that follows the coverage as the sensor turns.

use magfit::judge::{judge, JudgeOptions, Verdict};
use magfit::stream::{Pushed, Stream, StreamOptions};
use magfit::{fit, vector_error, FitOptions};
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
    let kept = stream.kept_in_order();
    let batch = judge(&kept, fit(&kept, &FitOptions::default()), &JudgeOptions::default());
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
