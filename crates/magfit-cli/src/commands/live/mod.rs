//! `magfit live`: calibrate from a stream of lines as the sensor turns — a serial port
//! (`--port`), standard input (piped from `ssh`, `nc`), a file, or a file another program
//! appends to (`--follow`).
//!
//! Three parts: `source` reads lines on a thread of its own (and records them);
//! [`Session`] turns them into samples for the core's [`magfit::stream::Stream`] and
//! knows what to show; a front end shows it — the terminal UI (`tui`) when standard
//! output is a terminal, else one line per refit (JSON for scripts, `--format json-lines`
//! and whenever standard output is not a terminal).

mod lines;
mod source;
mod tui;

pub use lines::{Line, LineReader};

use crate::args::{LiveArgs, LiveOutput, LiveSave, Units};
use crate::error::{CliError, EXIT_OK, EXIT_REJECT};
use crate::output::{pct, sig, FitReport};
use magfit::judge::{Judgement, Verdict};
use magfit::nalgebra::Vector3;
use magfit::stream::{Pushed, Stream, StreamOptions};
use serde::Serialize;
use source::{Ending, Event, Source};
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Where the terminal UI saves when `-o` is not given.
pub const DEFAULT_OUTPUT: &str = "magfit-live.json";

/// One refit, for scripts (and what the screen shows).
#[derive(Serialize, Clone)]
pub struct Update {
    samples: u64,
    kept: usize,
    bad_lines: u64,
    rate_hz: f64,
    verdict: Verdict,
    predicted_error: Option<f64>,
    coverage: f64,
    /// RMS of |calibrated| / field − 1.
    residual_rms: Option<f64>,
    progress: f64,
    /// Whether it is good enough to stop.
    settled: bool,
    /// The one instruction that helps most now.
    next: String,
    reasons: Vec<String>,
    offset: Option<[f64; 3]>,
    matrix: Option<[[f64; 3]; 3]>,
    field: Option<f64>,
}

/// A calibration session: the stream, how lines are read, and what was seen.
pub struct Session {
    stream: Stream,
    reader: LineReader,
    bad: u64,
    first_bad: Option<String>,
    lines: usize,
    started: Instant,
    paused: bool,
    /// The latest sample, for the screen's "you are here".
    last: Option<Vector3<f64>>,
    /// The missing direction the instruction names. It stays while it is still missing
    /// (within [`AIM_KEEP_DEG`]), so that the instruction does not jump from refit to refit
    /// while the calibration, and with it every direction, still moves.
    aim: Option<Vector3<f64>>,
}

/// See `Session::aim`.
const AIM_KEEP_DEG: f64 = 45.0;

impl Session {
    fn new(options: StreamOptions, reader: LineReader) -> Self {
        Session {
            stream: Stream::new(options),
            reader,
            bad: 0,
            first_bad: None,
            lines: 0,
            started: Instant::now(),
            paused: false,
            last: None,
            aim: None,
        }
    }

    /// Read one line; `true` when the stream refitted.
    fn line(&mut self, line: &str) -> bool {
        self.lines += 1;
        match self.reader.read(line) {
            Line::Sample(h) => {
                self.last = Some(h);
                let refitted = !self.paused && self.stream.push(h) == Pushed::Refitted;
                if refitted {
                    self.aim = self.missing().map(|m| m.direction);
                }
                refitted
            }
            Line::Bad(why) => {
                self.bad += 1;
                let number = self.lines;
                self.first_bad.get_or_insert_with(|| format!("line {number}: {why}"));
                false
            }
            Line::Header | Line::Nothing => false,
        }
    }

    /// Start again: nothing kept, the clock reset (the line format stays known).
    fn reset(&mut self) {
        self.stream.reset();
        self.started = Instant::now();
        self.last = None;
        self.aim = None;
    }

    /// The missing direction to name: the one named before while it is still missing,
    /// else the largest.
    fn missing(&self) -> Option<&magfit::judge::coverage::MissingDirection> {
        let missing = &self.stream.status()?.missing_directions;
        let keep = AIM_KEEP_DEG.to_radians().cos();
        let kept = self.aim.and_then(|aim| {
            missing
                .iter()
                .map(|m| (m, m.direction.dot(&aim)))
                .filter(|(_, c)| *c >= keep)
                .max_by(|a, b| a.1.total_cmp(&b.1))
                .map(|(m, _)| m)
        });
        kept.or(missing.first())
    }

    /// Samples per second since the start (or the last reset).
    fn rate(&self) -> f64 {
        self.stream.pushed() as f64 / self.started.elapsed().as_secs_f64().max(1e-9)
    }

    /// The calibrated direction of the latest sample.
    fn direction(&self) -> Option<Vector3<f64>> {
        let d = self.stream.calibration()?.apply(&self.last?);
        (d.norm() > 0.0).then(|| d.normalize())
    }

    fn update(&self) -> Update {
        let stream = &self.stream;
        let j = stream.status();
        let cal = stream.calibration();
        let missing = j.map_or(1.0, |j| 1.0 - j.coverage);
        // Short, for a person turning a board: the axis to point, and what is missing.
        let still = |m: &magfit::judge::coverage::MissingDirection| {
            format!(
                "point the {} axis along the Earth's field — {:.0} % of the sphere still missing",
                magfit::judge::coverage::axis_label(&m.direction),
                missing * 100.0
            )
        };
        let next = match j {
            _ if self.paused => "paused: p to go on".to_string(),
            Some(_) if stream.settled() => "good enough: stop".to_string(),
            Some(j) if j.verdict == Verdict::Accept => match self.missing() {
                Some(m) => format!("accepted, not yet settled: {}", still(m)),
                None => "accepted, not yet settled: keep turning a moment".to_string(),
            },
            Some(j) => self.missing().map(still).or_else(|| j.reasons.first().cloned()).unwrap_or_default(),
            None => "keep turning".to_string(),
        };
        Update {
            samples: stream.pushed(),
            kept: stream.kept().len(),
            bad_lines: self.bad,
            rate_hz: self.rate(),
            verdict: j.map_or(Verdict::Reject, |j| j.verdict),
            predicted_error: j.and_then(|j| j.predicted_error),
            coverage: j.map_or(0.0, |j| j.coverage),
            residual_rms: j.and_then(|j| j.fit.as_ref().ok()).map(|f| f.residual_rms),
            progress: stream.progress(),
            settled: stream.settled(),
            next,
            reasons: j.map_or_else(Vec::new, |j| j.reasons.clone()),
            offset: cal.map(|c| [c.offset.x, c.offset.y, c.offset.z]),
            matrix: cal.map(|c| std::array::from_fn(|r| std::array::from_fn(|k| c.matrix[(r, k)]))),
            field: cal.map(|c| c.field),
        }
    }
}

/// How a front end ended.
enum Stop {
    /// The user quit, or `--auto-stop` stopped.
    Quit,
    /// The input ended.
    Input(Ending),
}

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
    let mut session = Session::new(options, LineReader::new(Some(args.line_format)));
    let screen = args.format == LiveOutput::Text && std::io::stdout().is_terminal();
    let output = match (&args.output, screen) {
        (Some(p), _) => Some(p.clone()),
        (None, true) => Some(PathBuf::from(DEFAULT_OUTPUT)),
        (None, false) => None,
    };
    let stop = if screen {
        tui::run(&mut session, &events, args, &name, output.as_deref())?
    } else {
        lines(&mut session, &events, args.auto_stop)
    };
    if let Some(first) = &session.first_bad {
        eprintln!("magfit: warning: {name}: {} lines were not readings (first: {first})", session.bad);
    }
    if let Stop::Input(Ending::Failed { line, why }) = &stop {
        return Err(CliError::input(&name, Some(*line), why.clone()));
    }
    // The end: the judgement of everything read (the last one shown when nothing came
    // since), saved as `fit -o` writes it.
    let Some(judgement) = session.stream.up_to_date().cloned() else {
        return Err(CliError::input(
            &name,
            None,
            format!("only {} readings: too few to calibrate", session.stream.kept().len()),
        ));
    };
    if let Some(path) = &output {
        save(path, args.save_format, &name, &judgement)?;
    }
    // Back to the board, in µT: MotionCal's lines are the only ones whose units are known.
    let gone = matches!(stop, Stop::Input(Ending::Gone(_)));
    if let (Some(port), Ok(fit)) = (back.as_mut(), &judgement.fit) {
        if !matches!(session.reader.units(), Some(Units::Microtesla)) {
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
    let last = session.update();
    // After the screen, what it ended with stays on the terminal.
    let summary = match (screen, &output) {
        (true, Some(p)) => format!("{}\nsaved the calibration to {}\n", human(&last), p.display()),
        (true, None) => format!("{}\n", human(&last)),
        (false, _) => String::new(),
    };
    Ok((summary, if session.stream.accepted() { EXIT_OK } else { EXIT_REJECT }))
}

/// Without a screen: one JSON line per refit.
fn lines(session: &mut Session, events: &std::sync::mpsc::Receiver<Event>, auto_stop: bool) -> Stop {
    let mut out = std::io::stdout().lock();
    for event in events {
        match event {
            Event::Line(line) => {
                if session.line(&line) {
                    let shown = serde_json::to_string(&session.update()).expect("plain data serialises");
                    if writeln!(out, "{shown}").and_then(|_| out.flush()).is_err() {
                        return Stop::Quit;
                    }
                    if auto_stop && session.stream.settled() {
                        return Stop::Quit;
                    }
                }
            }
            Event::End(ending) => return Stop::Input(ending),
        }
    }
    Stop::Input(Ending::Finished)
}

/// Write the calibration of `judgement` to `path`, as `fit -o` does.
fn save(path: &Path, format: Option<LiveSave>, name: &str, judgement: &Judgement) -> Result<(), CliError> {
    let Ok(fit) = &judgement.fit else {
        return Err(CliError::input(name, None, "no calibration to save yet".into()));
    };
    let report = FitReport::new(name, &["x", "y", "z"].map(String::from), "live", fit, judgement);
    let format = format.unwrap_or(match magfit_analysis::fit::format_of(path) {
        crate::args::FitFormat::C => LiveSave::C,
        crate::args::FitFormat::Rust => LiveSave::Rust,
        _ => LiveSave::Json,
    });
    let text = match format {
        LiveSave::C => report.c_header(),
        LiveSave::Rust => report.rust_source(),
        LiveSave::Json => report.json(),
    };
    super::write_file(path, &text)
}

/// One line for people: count, coverage, prediction, verdict, progress, what to do.
fn human(u: &Update) -> String {
    let filled = (u.progress * 20.0).round() as usize;
    format!(
        "{:>7} samples  coverage {:>3.0} %  predicted {:>9}  {}  [{}{}]  {}{}",
        u.samples,
        u.coverage * 100.0,
        u.predicted_error.map_or("-".into(), pct),
        crate::output::verdict_word(u.verdict),
        "#".repeat(filled),
        "-".repeat(20 - filled.min(20)),
        u.next,
        u.field.map_or(String::new(), |f| format!("  (field {})", sig(f)))
    )
}
