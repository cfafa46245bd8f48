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

/// What the verdict is made from.
pub(crate) struct Evidence<'a> {
    pub fit: &'a Result<FitResult, Error>,
    pub predicted_error: Option<f64>,
    pub fuzzy_error: f64,
    pub coverage: f64,
    pub missing: &'a [MissingDirection],
    pub max_error: f64,
}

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
    let where_to = || match e.missing.first() {
        Some(m) => {
            let axis = super::coverage::axis_label(&m.direction);
            format!("; rotate the sensor so that its {axis} axis points along the Earth's field")
        }
        None => String::from("; rotate the sensor through more orientations"),
    };
    match e.fit {
        Err(err) => {
            reject = true;
            reasons.push(format!("no calibration can be fitted: {err}"));
        }
        Ok(fit) => {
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
                        "predicted full-sphere error {} exceeds the limit {}{}",
                        percent(p),
                        percent(e.max_error),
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
    let fuzzy = if e.fuzzy_error > e.max_error { "above" } else { "within" };
    reasons.push(format!("the paper's fuzzy judge predicts {} ({fuzzy} the limit)", percent(e.fuzzy_error)));
    reasons.push(format!("{:.0} % of the sphere's directions are covered", e.coverage * 100.0));
    (if reject { Verdict::Reject } else { Verdict::Accept }, reasons)
}
