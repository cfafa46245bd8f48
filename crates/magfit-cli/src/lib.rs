//! The `magfit` command line, as a library so that benchmarks and tests can reach its
//! input parsing and commands. The binary (`src/main.rs`) only dispatches.
//!
//! No mathematics lives here: it parses arguments and files, calls the `magfit` core and
//! formats results.

pub mod args;
pub mod commands;
pub mod error;
// The files' crate's modules, under the names the commands use.
use magfit_io::{input, output};
pub mod plot;
pub mod report;
pub mod terminal;
