//! magfit live's stopping rule measured on simulated hand-held streams, beside stopping
//! at the first accept and MotionCal's rule (`magfit evaluate --stream`).

use magfit::stream::StreamOptions;
use magfit_lab::sim::Coverage;

/// The stopping rule on the 45 simulated hand-held streams of `magfit evaluate --stream`
/// (nine coverages, five seeds; field 500 counts, σ 3): at most 1 in 40 stops above 1 %,
/// none above 1.5 %, fewer than stopping at the first accept, and at least 3× sooner than
/// MotionCal's rule on the streams both stop on. The same on 90 streams of other seeds.
#[test]
fn stopping_when_settled_is_rarely_early_never_far_off_and_soon() {
    use magfit_lab::stopping::{median_speedup, run_stream, stream_cases, summarise};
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

/// On noisy sensors, with every sample kept as `magfit live` keeps them on a computer
/// ([`magfit::stream::HOST_CAPACITY`]), full turns and walks of 3000 samples, seeds 0–4:
/// at σ 1 µT (2 % of the field) it stops no later than MotionCal's rule (the median of
/// MotionCal's samples over magfit's at least 1); at σ 2 µT it stops on at least 4 in 5 of
/// the streams whose batch fit is within 0.7 %; at every σ from 0.3 to 2 µT no stop is
/// above 1 %.
#[test]
fn on_noisy_sensors_live_stops_where_the_batch_fit_is_good() {
    use magfit::stream::HOST_CAPACITY;
    use magfit_lab::stopping::{median_speedup, run_stream_at, stream_samples_at};
    let options = StreamOptions { capacity: HOST_CAPACITY, ..StreamOptions::default() };
    for noise in [3.0, 5.0, 10.0, 20.0] {
        let (mut runs, mut good, mut stopped_on_good) = (Vec::new(), 0, 0);
        for coverage in [Coverage::Full, Coverage::Walk] {
            for seed in 0..5 {
                let r = run_stream_at(coverage, seed, noise, options);
                if let Some(s) = r.settled {
                    assert!(s.error <= 0.01, "σ {noise}: {r:?}");
                }
                let (samples, truth) = stream_samples_at(coverage, seed, noise);
                let batch = magfit::fit(&samples, &Default::default()).unwrap();
                if magfit::vector_error(&batch.calibration, &truth) <= 0.007 {
                    good += 1;
                    stopped_on_good += usize::from(r.settled.is_some());
                }
                runs.push(r);
            }
        }
        if noise == 10.0 {
            let speedup = median_speedup(&runs).unwrap();
            assert!(speedup >= 1.0, "σ 1 µT: {speedup}× MotionCal's samples");
        }
        if noise == 20.0 {
            assert!(good >= 8 && stopped_on_good * 5 >= good * 4, "σ 2 µT: {stopped_on_good} of {good}");
        }
    }
}
