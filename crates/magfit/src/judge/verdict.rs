//! Accept or reject, with reasons a person can act on.
//!
//! The decision rests on what predicts the full-sphere error best (see README,
//! "Evaluating the judges"): the information-based prediction against `max_error`, and
//! the fit's own sign that the data do not pin the ellipsoid down (a refinement that ran
//! away). The paper's fuzzy prediction and the coverage are reported beside it.

use super::coverage::MissingDirection;
use crate::fit::{FitResult, Warning};
use crate::Error;
use alloc::format;
use alloc::string::String;
use alloc::vec::Vec;

/// The judgement.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum Verdict {
    /// The data determine a calibration within `max_error`.
    Accept,
    /// They do not; the reasons say why and what to do.
    Reject,
}

impl Verdict {
    /// `accept` or `reject`, as in JSON.
    pub fn name(self) -> &'static str {
        match self {
            Verdict::Accept => "accept",
            Verdict::Reject => "reject",
        }
    }
}

/// What the verdict is made from.
pub(crate) struct Evidence<'a> {
    /// Every raw reading has length 1 (see [`NORMALISED`]).
    pub normalised: bool,
    pub fit: &'a Result<FitResult, Error>,
    pub predicted_error: Option<f64>,
    pub fuzzy_error: f64,
    pub coverage: f64,
    pub missing: &'a [MissingDirection],
    pub max_error: f64,
    pub outliers: Option<&'a super::Outliers>,
    /// The model fitted, when it has fewer parameters than the ellipsoid, and the ε its
    /// calibration has against the ellipsoid's.
    pub lack_of_fit: Option<(crate::fit::Model, f64)>,
    /// What a clipped axis leaves to extrapolation (included in `predicted_error`).
    pub clip: Option<super::clip::ClipExtrapolation>,
    /// The statistical prediction's parts.
    pub prediction: Option<super::fisher::Prediction>,
    /// When the samples are no shell at all (no fit, or one whose residual is above
    /// [`NOT_A_SHELL`]): the RMS angle of the raw readings about their mean direction,
    /// degrees.
    pub raw_spread_deg: Option<f64>,
    /// The gyroscope-aided calibration's check, when the fit is one.
    pub gyro: Option<&'a super::GyroCheck>,
    /// What the recording's rests showed.
    pub rests: Option<&'a crate::rests::RestCheck>,
}

/// The segments' field strengths spread by more than this: the field where the sensor
/// was turned is not uniform.
pub const FIELD_SPREAD: f64 = 0.01;

/// A fit whose residual is above this share of its field describes no shell: the samples
/// are a cloud (a sensor that was hardly turned) or a field that changed throughout.
pub const NOT_A_SHELL: f64 = 0.2;

/// Raw readings within this RMS angle of one direction, and no shell: the sensor was
/// hardly turned. (A turned sensor with an offset six times its field still spreads its
/// raw readings by 7–8°; a hand-carried, unturned one by 5–6°, BROAD trials 10 and 11.)
pub const NOT_TURNED_DEG: f64 = 15.0;

/// Raw readings whose lengths all lie within this of 1 were normalised before they were
/// recorded (some IMU drivers publish the field's direction only): they keep no trace of
/// the distortion, and a fit of them finds the unit sphere. A real magnetometer's noise
/// alone spreads the lengths by 1e-4 of the field or more.
pub const NORMALISED: f64 = 1e-5;

/// Fewer samples than this are never accepted: the prediction scales with the noise
/// estimated from the residual, which with N − 9 degrees of freedom can be far below the
/// truth when N is small (a fit of 10 samples through 9 parameters has almost no residual
/// and predicts almost no error). From 50 (41 degrees of freedom) the estimated noise is
/// above 0.74 of the true one with 99 % probability; on simulated streams, accepting from
/// 10 samples handed over calibrations 2–64 % off (`magfit evaluate --stream`).
pub const MIN_ACCEPT_SAMPLES: usize = 50;

/// A robust fit that leaves out more than this share of the samples is not trusted to
/// have found the one calibration the recording holds.
pub const MAX_DROPPED: f64 = 0.25;

/// A robust fit that leaves out more than this share kept a minority: the fit itself is
/// in doubt, and no disturbance is blamed (x-io's steady, little-turned recording once
/// lost 79 % of its samples as "disturbed" to a fit 80 % off in field).
pub const MINORITY: f64 = 0.5;

fn percent(x: f64) -> String {
    if x >= 10.0 {
        String::from("over 1000 %")
    } else {
        format!("{:.2} %", x * 100.0)
    }
}

pub(crate) fn verdict(e: &Evidence<'_>) -> (Verdict, Vec<String>) {
    let mut reasons = Vec::new();
    let mut reject = false;
    // What to do about a large predicted error: turn the sensor where samples are missing;
    // where none are, the cause is not coverage, and the advice says what it is.
    let residual = e.fit.as_ref().map_or(0.0, |f| f.residual_rms);
    let unturned = e.raw_spread_deg.filter(|&d| d < NOT_TURNED_DEG);
    if let Some(d) = unturned {
        reject = true;
        reasons.push(format!(
            "the sensor was hardly turned: its raw readings all point within {d:.1}° (RMS) of one direction \
             and describe no shell, so they cannot show its calibration; turn it through every orientation \
             (roll it over, point each axis up and down)"
        ));
    }
    if e.normalised {
        reject = true;
        reasons.push(String::from(
            "every raw reading has length 1: they were normalised (divided by their length) before they were \
             recorded, which keeps only their direction and hides the distortion a calibration must undo; record \
             the magnetometer's raw output",
        ));
    }
    let where_to = || {
        match (e.missing.first(), e.lack_of_fit) {
        _ if unturned.is_some() => String::from("; turn the sensor through every orientation"),
        _ if e.clip.is_some_and(|c| c.error > 0.5 * e.max_error) => String::from(
            "; the directions past the clip cannot be recorded in this range: lower the gain (a wider range) or \
             move the sensor away from the magnet, and record again",
        ),
        (_, Some((model, lof))) if lof > 0.5 * e.max_error => format!(
            "; the {} model cannot represent this sensor's soft iron (it alone leaves {}): fit --model ellipsoid",
            model.name(),
            percent(lof)
        ),
        (Some(m), _) => {
            let axis = super::coverage::axis_label(&m.direction);
            format!("; rotate the sensor so that its {axis} axis points along the Earth's field")
        }
        (None, _) if e.coverage >= 0.9 => format!(
            "; the data cover the sphere, so it is their noise (residual {} of the field) that limits the \
             fit: record more samples, more slowly, away from magnets and electronics",
            percent(residual)
        ),
        (None, _) => String::from("; rotate the sensor through more orientations"),
    }
    };
    match e.fit {
        Err(err) => {
            reject = true;
            reasons.push(format!("no calibration can be fitted: {err}"));
        }
        Ok(fit) => {
            if fit.samples < MIN_ACCEPT_SAMPLES {
                reject = true;
                reasons.push(format!(
                    "only {} samples: too few to tell the noise from the fit (at least {MIN_ACCEPT_SAMPLES}); keep \
                     turning the sensor",
                    fit.samples
                ));
            }
            for w in &fit.warnings {
                if let Warning::RefinementRejected { reason } = w {
                    reject = true;
                    reasons.push(format!(
                        "the data do not pin the ellipsoid down: the geometric fit finds a very different \
                         one almost as good ({reason}){}",
                        where_to()
                    ));
                }
            }
            if let Some((model, lof)) = e.lack_of_fit {
                if lof > 0.5 * e.max_error {
                    reasons.push(format!(
                        "the {} model cannot represent what the nine-parameter ellipsoid finds: calibrating with \
                         it leaves a full-sphere error of {} (included in the prediction)",
                        model.name(),
                        percent(lof)
                    ));
                }
            }
            if let Some(c) = e.clip.filter(|c| c.error > 0.1 * e.max_error) {
                reasons.push(format!(
                    "the {} axis's clip cuts off {:.0} % of its range, and the fit follows what it is given: \
                     clipped {:.0} % further in, it moves by {}, which extrapolates to {} past the clip \
                     (included in the prediction)",
                    ["x", "y", "z"][c.axis],
                    c.beyond * 100.0,
                    super::clip::STEP * 100.0,
                    percent(c.moved),
                    percent(c.error)
                ));
            }
            match e.predicted_error {
                None => {
                    reject = true;
                    reasons.push(format!(
                        "the data do not determine all nine calibration parameters{}",
                        where_to()
                    ));
                }
                Some(p) if p > e.max_error => {
                    reject = true;
                    reasons.push(format!(
                        "predicted full-sphere error {} exceeds the limit {}{}{}",
                        percent(p),
                        percent(e.max_error),
                        match (e.clip, e.prediction) {
                            // The clip's line above says what decided.
                            (Some(c), Some(s)) if c.error > s.error => "",
                            _ => cause(e.prediction.as_ref()),
                        },
                        where_to()
                    ));
                }
                Some(p) => reasons.push(format!(
                    "predicted full-sphere error {} is within the limit {}",
                    percent(p),
                    percent(e.max_error)
                )),
            }
        }
    }
    if let Some(out) = e.outliers {
        reject |= outlier_reasons(out, e.max_error, &mut reasons);
    }
    if let Some(g) = e.gyro {
        gyro_reasons(g, e.predicted_error, e.max_error, &mut reasons);
    }
    if let Some(r) = e.rests {
        rest_reasons(r, &mut reasons);
    }
    let fuzzy = if e.fuzzy_error > e.max_error { "above" } else { "within" };
    reasons.push(format!("the paper's fuzzy judge predicts {} ({fuzzy} the limit)", percent(e.fuzzy_error)));
    match unturned {
        Some(_) => reasons.push(format!(
            "the coverage of {:.0} % is that of a fit to a cloud of readings, not of the sensor's turning",
            e.coverage * 100.0
        )),
        None => reasons.push(format!("{:.0} % of the sphere's directions are covered", e.coverage * 100.0)),
    }
    (if reject { Verdict::Reject } else { Verdict::Accept }, reasons)
}

/// What the gyroscope-aided calibration showed, for a person.
fn gyro_reasons(g: &super::GyroCheck, predicted: Option<f64>, max_error: f64, reasons: &mut Vec<String>) {
    let bias = match g.gyro_bias {
        Some(b) => {
            format!("its bias ({:.4}, {:.4}, {:.4}) rad/s taken out from the still stretches", b.x, b.y, b.z)
        }
        None => String::from("no bias taken out: the sensor was never still for half a second"),
    };
    reasons.push(format!(
        "calibrated with the gyroscope: {} readings in {} segments, lag {:.1} ms, residual {:.3}, {bias}",
        g.samples,
        g.segments,
        g.lag * 1e3,
        g.residual_rms
    ));
    let spread = g.field_spread > FIELD_SPREAD;
    if spread {
        reasons.push(format!(
            "the field's strength differs by {} (RMS) from one stretch of the recording to another: it is not \
             uniform where the sensor was turned (steel, a desk, a building's field gradient)",
            percent(g.field_spread)
        ));
    }
    if let Some(d) = g.blind_difference {
        if d > max_error.max(2.0 * predicted.unwrap_or(0.0)) {
            reasons.push(format!(
                "a calibration from the magnetometer alone would be {} off this one{}: the sensor rested, or was \
                 turned, in a field that differs from place to place; this calibration does not depend on \
                 that, one without the gyroscope would: turn the sensor in place, away from steel and desks",
                percent(d),
                if spread { "" } else { " (the field's strength or the rests pull it)" }
            ));
        }
    }
}

/// What the rests showed, for a person.
fn rest_reasons(r: &crate::rests::RestCheck, reasons: &mut Vec<String>) {
    if r.left_out > 0 {
        reasons.push(format!(
            "the sensor lay still {} time{} ({:.1} s, {} samples): one sample per {} s of each rest was fitted, so \
             that the directions it rested in do not outweigh the turning",
            r.rests,
            if r.rests == 1 { "" } else { "s" },
            r.seconds,
            r.samples,
            crate::rests::BLOCK_SECONDS
        ));
    }
    if let (Some(m), Some(s)) = (r.margin, r.largest) {
        reasons.push(format!(
            "where it rested (samples {}–{}, {:.1} s) the field is {} {} than where it was turned: the field is \
             not uniform here (steel, a desk, a building's gradient), which can pull a calibration from the \
             magnetometer alone by more than its noise shows, so the prediction is multiplied by {m}; turn the \
             sensor in place, away from steel and desks, or calibrate with --gyro",
            s.start,
            s.end.saturating_sub(1),
            s.seconds,
            percent(s.field_step.abs()),
            if s.field_step < 0.0 { "weaker" } else { "stronger" }
        ));
    }
}

/// Reasons from what the robust fit left out; whether they reject.
/// Which of the prediction's covariances decided it, when not the one of independent noise.
fn cause(p: Option<&super::fisher::Prediction>) -> &'static str {
    match p {
        Some(p) if p.directional > p.independent.max(p.consecutive) && p.directional > 1.2 * p.independent => {
            " (the residual varies from direction to direction more than noise does, so each direction \
             counts once, however many samples it holds)"
        }
        Some(p) if p.consecutive > 1.2 * p.independent => {
            " (the residual is correlated from sample to sample, so the samples carry the information of fewer)"
        }
        _ => "",
    }
}

fn outlier_reasons(out: &super::Outliers, max_error: f64, reasons: &mut Vec<String>) -> bool {
    use crate::faults::FaultKind;
    let mut reject = false;
    let span = |f: &crate::faults::Fault| {
        let (a, b) = (f.ranges.first().map_or(0, |r| r.0), f.ranges.last().map_or(0, |r| r.1));
        format!("samples {a}–{}", b.saturating_sub(1))
    };
    for f in &out.faults {
        match f.kind {
            FaultKind::CalibrationChange => {
                reject = true;
                reasons.push(format!(
                    "the calibration changed during the recording ({}): the offset moved by {:.0} % of the \
                     field, so no one calibration serves the whole file; record again with nothing magnetic \
                     moving with the sensor, or calibrate each part on its own",
                    span(f),
                    f.size.unwrap_or(0.0) * 100.0
                ));
            }
            FaultKind::Drift => {
                let size = f.size.unwrap_or(0.0);
                let over = size > max_error;
                reject |= over;
                reasons.push(format!(
                    "the offset drifted by {} between the start and the end of the recording{}; let the \
                     sensor warm up before calibrating, and calibrate at the temperature it works at",
                    percent(size),
                    if over { ", more than the limit" } else { "" }
                ));
            }
            // A fit that kept a minority blames no magnet: it is the fit that is in doubt.
            FaultKind::Disturbance if out.fraction() > MINORITY => {}
            FaultKind::Disturbance => reasons.push(format!(
                "{} disturbed samples were left out ({}): keep the sensor away from magnets, steel and \
                 electronics while recording",
                f.count,
                f.ranges.iter().take(3).map(|&(a, b)| format!("{a}–{}", b - 1)).collect::<Vec<_>>().join(", ")
            )),
            // The cause, not the wiring: the field past the limit is beyond the sensor's range.
            FaultKind::Saturated if !f.limits.is_empty() => reasons.push(format!(
                "{} saturates at {} in {} samples: the field there is beyond the sensor's range, and the \
                 directions past it are missing — lower the gain (a wider range) or move the sensor away from the \
                 magnet",
                ["x", "y", "z"][f.axis.unwrap_or(0).min(2)],
                f.limits.iter().map(|l| format!("{l:+}")).collect::<Vec<_>>().join(" and "),
                f.count - f.beside
            )),
            FaultKind::Zeros | FaultKind::Stuck | FaultKind::StuckAxis | FaultKind::Saturated => {
                reasons.push(format!(
                    "{} samples were glitches ({}) and were left out: check the sensor's wiring and its range setting",
                    f.count,
                    f.kind.name()
                ))
            }
            FaultKind::Spike => {}
        }
    }
    let fraction = out.fraction();
    if fraction > MINORITY {
        reject = true;
        reasons.push(format!(
            "the robust fit kept only {:.0} % of the samples: a minority is not to be trusted as the sensor's \
             calibration, and more likely the fit is wrong (the samples cover too little of the sphere to pin \
             it down) than most of the recording disturbed; turn the sensor through more orientations \
             (`--keep-outliers` shows the fit of every sample)",
            (1.0 - fraction) * 100.0
        ));
    } else if fraction > MAX_DROPPED {
        reject = true;
        reasons.push(format!(
            "{:.0} % of the samples do not fit the calibration (more than {:.0} %): the recording holds \
             more than one field; record again away from magnetic disturbances",
            fraction * 100.0,
            MAX_DROPPED * 100.0
        ));
    } else if out.dropped > 0 {
        reasons.push(format!(
            "{} of {} samples ({:.1} %) were left out of the fit",
            out.dropped,
            out.samples,
            fraction * 100.0
        ));
    }
    reject
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::faults::{Fault, FaultKind};

    fn disturbed(dropped: usize) -> super::super::Outliers {
        let fault = Fault {
            kind: FaultKind::Disturbance,
            count: dropped,
            ranges: alloc::vec![(0, dropped)],
            size: Some(0.8),
            axis: None,
            limits: Vec::new(),
            beside: 0,
        };
        super::super::Outliers { samples: 100, dropped, faults: alloc::vec![fault] }
    }

    #[test]
    fn a_robust_fit_that_kept_a_minority_doubts_itself_and_blames_no_magnet() {
        let mut reasons = Vec::new();
        assert!(outlier_reasons(&disturbed(79), 0.01, &mut reasons));
        let all = reasons.join("\n");
        assert!(all.contains("kept only 21 % of the samples"), "{all}");
        assert!(!all.contains("magnets"), "{all}");
        // A few disturbed samples are still blamed on what disturbed them.
        let mut reasons = Vec::new();
        assert!(!outlier_reasons(&disturbed(5), 0.01, &mut reasons));
        assert!(reasons.join("\n").contains("keep the sensor away from magnets"));
    }
}
