//! The `magfit` command line, as a library so that benchmarks and tests can reach its
//! input parsing and commands. The binary (`src/main.rs`) only dispatches.
//!
//! No mathematics and no calibration decision lives here: it parses arguments, calls
//! `magfit-analysis` (the answer every front end gets), prints and sets the exit code.

pub mod args;
pub mod commands;
pub mod error;
// The files' crate's modules, under the names the commands use.
use magfit_io::output;
pub mod terminal;
// The report's figures, which `experiment` draws too.
pub use magfit_analysis::report::plot;
