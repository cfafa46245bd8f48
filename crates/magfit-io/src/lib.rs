//! # magfit-io — magfit's files
//!
//! The one place that reads sample files and the one place that writes results, shared
//! by the command line and the Python binding:
//!
//! * [`source`] — where the bytes come from: a path, standard input, or bytes in memory
//!   with a file name.
//! * [`input`] — CSV, TSV, semicolon or space separated text; the magnetometer's columns
//!   chosen by name, by `--columns`, or guessed; every problem named with its file and
//!   line ([`Error`]).
//! * [`shapes`] — the other shapes readings come in (MotionCal's `Raw:`/`Uni:` lines,
//!   label–value lines, JSON lines, a serial monitor's time stamps) and a table's prelude
//!   (a banner, names in a comment, a row of units).
//! * [`logs`] — flight logs (PX4 ULog), read as the table of their magnetometer's
//!   messages.
//! * [`output`] — the documents of `magfit fit` and `magfit judge` (text and JSON) and the
//!   firmware formats: C, Rust, ArduPilot, PX4, ROS.
//! * [`motioncal`] — MotionCal's calibration packet, which the boards' sketches store.
//! * [`live`] — a live calibration session: lines of a stream read as samples, the
//!   stream's refits, the next instruction and when to stop, for every front end.
//! * [`colour`] — the verdict's colour on a terminal, never in a file or a pipe.
#![forbid(unsafe_code)]

pub mod colour;
mod error;
pub mod input;
pub mod live;
pub mod logs;
pub mod motioncal;
pub mod names;
pub mod output;
pub mod shapes;
pub mod source;

pub use error::Error;
pub use source::Source;
