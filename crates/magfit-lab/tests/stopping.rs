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
