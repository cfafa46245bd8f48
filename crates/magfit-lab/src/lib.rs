//! # magfit-lab — the simulator and the harnesses that measure magfit
//!
//! Research tools, kept apart from the product so that the core's API is the
//! calibration only:
//!
//! * [`sim`] — the paper's error model (eq. 1) simulated: distortions, coverage patterns,
//!   realistic residuals, faults; `magfit simulate`.
//! * [`evaluate`] — how well each judge predicts the actual error on simulated windows,
//!   and the fuzzy system's tuning; `magfit evaluate`, `magfit tune-fuzzy`.
//! * [`experiment`] — the paper's section-4 experiment rerun; `magfit experiment`.
//! * [`robustness`] — the robust fit against faults, beside Magneto's rule ([`magneto`]).
//! * [`reference`](mod@reference) — the blind judgement scored against an optical truth (BROAD);
//!   `magfit evaluate --reference`.
//! * `logs` (feature `logs`) — flight logs of every kind magfit reads, written from
//!   known readings, for the readers' tests and benches.
//! * [`stopping`] — live stopping against MotionCal's rule ([`motioncal`]);
//!   `magfit evaluate --stream`.
//!
//! The commands' documents (what `magfit simulate`, `evaluate`, `tune-fuzzy` and
//! `experiment` read, write and print), behind plain options, so that the command line only
//! parses flags and writes: [`simulate`](mod@simulate), [`evaluate_report`],
//! [`reference_report`], [`stopping_report`], [`experiment_report`].
#![forbid(unsafe_code)]
#![warn(missing_docs)]
#![allow(clippy::neg_cmp_op_on_partial_ord)]

extern crate alloc;

pub mod evaluate;
pub mod evaluate_report;
pub mod experiment;
pub mod experiment_report;
pub mod heading;
#[cfg(feature = "logs")]
pub mod logs;
pub mod magneto;
pub mod motioncal;
pub mod reference;
pub mod reference_report;
pub mod robustness;
pub mod sim;
pub mod simulate;
pub mod stopping;
pub mod stopping_report;
pub mod vehicle;
