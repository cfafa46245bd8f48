//! # magfit-analysis — one answer for every front end
//!
//! A recording and the options in; out, the answer `magfit fit`, `judge`, `report`,
//! `apply`, `clean` and `quick` give: which path was taken and why, the calibration(s),
//! the judgement, the heading and the alignment, the site, the deviation curve, the motor
//! terms, and every report (text, JSON, firmware formats, HTML). The command line, the
//! Python package and the browser page call these functions; none of them chooses a path
//! of its own.
//!
//! ```no_run
//! use magfit_analysis::{fit, Input, Options};
//! use magfit_io::Source;
//!
//! let input = Input::new(Source::from_arg("tests/data/real/hamagure_set1/data-set_1.csv"), Default::default());
//! let answer = fit(&input, &Options::default()).expect("a calibration");
//! println!("{} path:\n{}", answer.path(), answer.text().expect("its text"));
//! ```
//!
//! * [`reading`] — the recording's magnetometer(s), more of its columns, its time;
//! * [`recording`] — everything a recording holds, for a front end that shows it;
//! * [`mod@fit`], [`mod@judge`], [`report`], [`apply`], [`clean`], [`quick`] — the analyses;
//! * [`accel`], [`vehicle`], [`attitude`], [`oriented`] — the paths beside the sphere;
//! * [`site`], [`units`] — the site's field and what the fitted field says of units;
//! * [`options`] — what every front end may ask, under the command line's names.
#![forbid(unsafe_code)]

pub mod accel;
pub mod apply;
pub mod attitude;
pub mod clean;
pub mod fit;
pub mod judge;
pub mod options;
pub mod oriented;
pub mod quick;
pub mod reading;
pub mod recording;
pub mod report;
pub mod site;
pub mod truth;
pub mod units;
pub mod vehicle;

pub use fit::{fit, Answer};
pub use judge::{judge, judge_one, Judged};
pub use magfit_io::Error;
pub use options::Options;
pub use reading::{Input, Notice};
