//! `magfit`: a thin command line over the `magfit` library. Arguments become calls,
//! results become output, errors become one line and an exit code.

use clap::Parser;

use magfit_cli::error::{EXIT_ERROR, EXIT_OK};
use magfit_cli::{args, commands, terminal};
use std::io::Write;
use std::process::ExitCode;

fn main() -> ExitCode {
    // Argument errors as every other error: one `magfit: error:` line, then the usage.
    let cli = match args::Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) if !e.use_stderr() => e.exit(),
        Err(e) => {
            let rendered = e.render().to_string();
            let mut lines = rendered.lines();
            let first = lines.next().unwrap_or("bad arguments").trim_start_matches("error: ");
            let label = terminal::stderr_paint("magfit: error:", terminal::Colour::Red);
            eprintln!("{label} {first}");
            // A value refused by its check is the one line; other mistakes show the usage.
            let value = e.kind() == clap::error::ErrorKind::ValueValidation;
            let usage = lines.filter(|l| !l.trim().is_empty() && !l.starts_with("For more information"));
            for line in usage.filter(|_| !value) {
                eprintln!("{line}");
            }
            return ExitCode::from(EXIT_ERROR);
        }
    };
    let result = match &cli.command {
        args::Command::Fit(a) => commands::fit::run(a),
        args::Command::Apply(a) => commands::apply::run(a).map(|t| (t, EXIT_OK)),
        args::Command::Judge(a) => commands::judge::run(a),
        args::Command::Live(a) => commands::live::run(a),
        args::Command::Experiment(a) => commands::experiment::run(a).map(|t| (t, EXIT_OK)),
        args::Command::Report(a) => commands::report::run(a).map(|t| (t, EXIT_OK)),
        args::Command::Evaluate(a) => commands::evaluate::run(a).map(|t| (t, EXIT_OK)),
        args::Command::TuneFuzzy(a) => commands::tune::run(a).map(|t| (t, EXIT_OK)),
        args::Command::Clean(a) => commands::clean::run(a).map(|t| (t, EXIT_OK)),
        args::Command::Simulate(a) => commands::simulate::run(a).map(|t| (t, EXIT_OK)),
        args::Command::Quick(a) => commands::quick::run(a).map(|t| (t, EXIT_OK)),
    };
    match result {
        Ok((text, code)) => {
            let mut stdout = std::io::stdout().lock();
            // A closed pipe (`magfit … | head`) is not an error worth a message.
            let _ = stdout.write_all(text.as_bytes()).and_then(|_| stdout.flush());
            ExitCode::from(code)
        }
        Err(e) => {
            let label = terminal::stderr_paint("magfit: error:", terminal::Colour::Red);
            eprintln!("{label} {e}");
            ExitCode::from(EXIT_ERROR)
        }
    }
}
