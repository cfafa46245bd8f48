//! `magfit`: a thin command line over the `magfit` library. Arguments become calls,
//! results become output, errors become one line and an exit code.

mod args;
mod commands;
mod error;
mod input;
mod output;

use clap::Parser;
use error::{EXIT_ERROR, EXIT_OK};
use std::io::Write;
use std::process::ExitCode;

fn main() -> ExitCode {
    let cli = args::Cli::parse();
    let result = match &cli.command {
        args::Command::Fit(a) => commands::fit::run(a),
        args::Command::Apply(a) => commands::apply::run(a),
        args::Command::Simulate(a) => commands::simulate::run(a),
    };
    match result {
        Ok(text) => {
            let mut stdout = std::io::stdout().lock();
            // A closed pipe (`magfit … | head`) is not an error worth a message.
            let _ = stdout.write_all(text.as_bytes()).and_then(|_| stdout.flush());
            ExitCode::from(EXIT_OK)
        }
        Err(e) => {
            eprintln!("magfit: error: {e}");
            ExitCode::from(EXIT_ERROR)
        }
    }
}
