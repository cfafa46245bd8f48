//! `magfit live`: calibrate from a stream of lines as the sensor turns — a serial port
//! (`--port`), standard input (piped from `ssh`, `nc`), a file, or a file another program
//! appends to (`--follow`).
//!
//! Three parts: `source` reads lines on a thread of its own (and records them);
//! [`magfit_io::live::Session`] turns them into samples for the core's
//! [`magfit::stream::Stream`] and knows what to show; a front end shows it — the terminal UI
//! (`tui`) when standard output is a terminal, else one line per refit (JSON for scripts,
//! `--format json-lines` and whenever standard output is not a terminal).

mod save;
mod source;
mod tui;

use crate::args::{LiveArgs, LiveFormat, LiveOutput};
use crate::error::{CliError, EXIT_OK, EXIT_REJECT};
use magfit::stream::StreamOptions;
use magfit_io::live::{LineFormat, LineReader, Session};
use source::{Ending, Event, Source, Stop};
use std::io::{IsTerminal, Write};
use std::path::PathBuf;
use std::time::Instant;

/// Where the terminal UI saves when `-o` is not given.
pub const DEFAULT_OUTPUT: &str = "magfit-live.json";

pub fn run(args: &LiveArgs) -> Result<(String, u8), CliError> {
    let options = StreamOptions {
        capacity: args.capacity,
        refit_every: args.refit_every,
        judge: args.judge.options(args.known),
        settle: Default::default(),
    };
    if args.capacity < 100 || args.refit_every == 0 {
        return Err(CliError::input("--capacity", None, "at least 100, and --refit-every at least 1".into()));
    }
    let mut source = match &args.port {
        Some(path) => Source::port(path, args.baud, args.send.is_some())?,
        None => Source::file(args.source.as_deref(), args.follow)?,
    };
    let record = match &args.record {
        Some(p) => Some(
            std::fs::File::create(p)
                .map_err(|e| CliError::input(&p.display().to_string(), None, e.to_string()))?,
        ),
        None => None,
    };
    let name = source.name.clone();
    let mut back = source.back.take();
    let events = source.spawn(record);
    let format = match args.line_format {
        LiveFormat::Auto => LineFormat::Auto,
        LiveFormat::Raw => LineFormat::Raw,
        LiveFormat::Uni => LineFormat::Uni,
        LiveFormat::Xyz => LineFormat::Xyz,
        LiveFormat::Csv => LineFormat::Csv,
    };
    // The session's clock: seconds since now.
    let epoch = Instant::now();
    let mut session = Session::new(options, LineReader::new(Some(format)), 0.0);
    let screen = args.format == LiveOutput::Text && std::io::stdout().is_terminal();
    let output = match (&args.output, screen) {
        (Some(p), _) => Some(p.clone()),
        (None, true) => Some(PathBuf::from(DEFAULT_OUTPUT)),
        (None, false) => None,
    };
    let stop = if screen {
        tui::run(&mut session, epoch, &events, args, &name, output.as_deref())?
    } else {
        lines(&mut session, epoch, &events, args.auto_stop)
    };
    if let Some(first) = session.first_bad() {
        eprintln!(
            "magfit: warning: {name}: {} lines were not readings (first: {first})",
            session.bad_lines()
        );
    }
    if let Stop::Input(Ending::Failed { line, why }) = &stop {
        return Err(CliError::input(&name, Some(*line), why.clone()));
    }
    // The end: the judgement of everything read (the last one shown when nothing came
    // since), saved as `fit -o` writes it.
    let Some(judgement) = session.up_to_date().cloned() else {
        return Err(CliError::input(
            &name,
            None,
            format!("only {} readings: too few to calibrate", session.stream().kept().len()),
        ));
    };
    if let Some(path) = &output {
        save::save(path, args.save_format, &name, &judgement)?;
    }
    // Back to the board, in µT: MotionCal's lines are the only ones whose units are known.
    let gone = matches!(stop, Stop::Input(Ending::Gone(_)));
    if let (Some(port), Ok(fit)) = (back.as_mut(), &judgement.fit) {
        if !session.reader().microtesla() {
            return Err(CliError::input(
                &name,
                None,
                "--send motioncal needs Raw: or Uni: lines (µT)".into(),
            ));
        }
        if !gone {
            let packet = magfit_io::motioncal::packet(&fit.calibration);
            port.write_all(&packet)
                .and_then(|_| port.flush())
                .map_err(|e| CliError::input(&name, None, format!("cannot send the calibration: {e}")))?;
            eprintln!("magfit: sent the calibration to {name} (MotionCal's packet)");
        }
    }
    if let Stop::Input(Ending::Gone(why)) = stop {
        let kept = match (&args.record, &output) {
            (Some(_), Some(_)) => " (the recording and the last calibration are kept)",
            (Some(_), None) => " (the recording is kept)",
            (None, Some(_)) => " (the last calibration is kept)",
            (None, None) => "",
        };
        return Err(CliError::input(&name, None, format!("{why}{kept}")));
    }
    let last = session.update(epoch.elapsed().as_secs_f64());
    // After the screen, what it ended with stays on the terminal.
    let summary = match (screen, &output) {
        (true, Some(p)) => format!("{}\nsaved the calibration to {}\n", last.summary(), p.display()),
        (true, None) => format!("{}\n", last.summary()),
        (false, _) => String::new(),
    };
    Ok((summary, if session.stream().accepted() { EXIT_OK } else { EXIT_REJECT }))
}

/// Without a screen: one JSON line per refit, until the input ends, the reader goes, or
/// (`--auto-stop`) the session is done.
fn lines(
    session: &mut Session,
    epoch: Instant,
    events: &std::sync::mpsc::Receiver<Event>,
    auto_stop: bool,
) -> Stop {
    let mut out = std::io::stdout().lock();
    for event in events {
        match event {
            Event::Line(line) => {
                if session.line(&line) {
                    let shown = session.update(epoch.elapsed().as_secs_f64()).json();
                    if writeln!(out, "{shown}").and_then(|_| out.flush()).is_err() {
                        return Stop::Quit;
                    }
                    if auto_stop && session.done() {
                        return Stop::Quit;
                    }
                }
            }
            Event::End(ending) => return Stop::Input(ending),
        }
    }
    Stop::Input(Ending::Finished)
}
