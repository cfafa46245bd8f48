//! A sensor that was hardly turned gives a cloud of readings around one vector, to which
//! an ellipsoid can still be fitted (a tiny one, "covering" every direction). The
//! judgement must refuse it as not turned — not blame the noise — and must not say so of
//! a turned sensor, however large its offset or noise.

use magfit::judge::Verdict;
use magfit::nalgebra::Vector3;
use magfit_lab::sim::{Coverage, Simulation};

fn judged(samples: Vec<Vector3<f64>>) -> magfit::judge::Judgement {
    magfit::calibrate(samples, &magfit::Options::default()).judgement
}

fn says_not_turned(j: &magfit::judge::Judgement) -> bool {
    j.reasons.iter().any(|r| r.contains("hardly turned"))
}

#[test]
fn a_cloud_around_one_vector_is_refused_as_not_turned() {
    for seed in 0..5 {
        // Within 4° of one orientation, 2 % noise: a sensor carried, not turned.
        let mut s = Simulation::new(Coverage::Cap(4.0), 3000, seed);
        s.noise = 0.02 * s.field;
        s.parts.offset = Vector3::new(3.0, -8.0, 5.0);
        let j = judged(s.run().samples);
        assert_eq!(j.verdict, Verdict::Reject, "seed {seed}");
        assert!(says_not_turned(&j), "seed {seed}: {:?}", j.reasons);
        assert!(!j.reasons.iter().any(|r| r.contains("it is their noise")), "{:?}", j.reasons);
    }
}

#[test]
fn a_turned_sensor_is_never_called_unturned() {
    for (offset, noise) in [(0.0, 0.01), (6.0, 0.01), (6.0, 0.08), (1.5, 0.15)] {
        let mut s = Simulation::new(Coverage::Full, 2000, 3);
        s.noise = noise * s.field;
        s.parts.offset = Vector3::new(offset, -0.3 * offset, 0.2 * offset) * s.field;
        let j = judged(s.run().samples);
        assert!(!says_not_turned(&j), "offset {offset} F, noise {noise}: {:?}", j.reasons);
    }
}
