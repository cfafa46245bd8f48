//! `magfit live`: calibrate from a stream of lines as the sensor turns — a serial port
//! (`--port`), standard input (piped from `ssh`, `nc`), a file, or a file another program
//! appends to (`--follow`). Each refit of the core's [`magfit::stream::Stream`] prints one line: JSON
//! for scripts (`--format json-lines`, and whenever standard output is not a terminal), or
//! a line for people with the one instruction that helps most.

use crate::args::{LiveArgs, LiveFormat, LiveOutput, Units};
use crate::error::{CliError, EXIT_OK, EXIT_REJECT};
use crate::output::{pct, sig, FitReport};
use magfit::nalgebra::Vector3;
use magfit::stream::{Pushed, Stream, StreamOptions};
use serde::Serialize;
use std::io::{BufRead, IsTerminal, Write};
use std::time::{Duration, Instant};

/// How a line becomes a sample.
#[derive(Debug, Clone, Default)]
pub struct LineReader {
    format: Option<LiveFormat>,
    /// Columns named by a CSV header.
    columns: Option<[usize; 3]>,
    /// The format of the readings so far (`Auto` once they were of several), and of the
    /// line being read.
    seen: Option<LiveFormat>,
    current: Option<LiveFormat>,
}

/// What a line held.
#[derive(Debug, Clone, PartialEq)]
pub enum Line {
    /// A magnetometer reading, in the stream's units (µT for MotionCal's lines).
    Sample(Vector3<f64>),
    /// A CSV header: its magnetometer columns are used from now on.
    Header,
    /// Blank, or a comment.
    Nothing,
    /// Not a reading, and why.
    Bad(String),
}

impl LineReader {
    /// A reader of `format` (`None`: told by each line).
    pub fn new(format: Option<LiveFormat>) -> Self {
        LineReader {
            format: format.filter(|f| *f != LiveFormat::Auto),
            columns: None,
            seen: None,
            current: None,
        }
    }

    /// The units of the readings so far: µT when every one came from MotionCal's lines.
    pub fn units(&self) -> Option<Units> {
        match self.seen {
            Some(LiveFormat::Raw | LiveFormat::Uni) => Some(Units::Microtesla),
            _ => None,
        }
    }

    /// MotionCal's `Raw:` lines are nine integers, the magnetometer last in counts of
    /// 0.1 µT; `Uni:` lines nine numbers, the magnetometer last in µT; a plain line is
    /// three numbers (x, y, z) or more with the reading last (t, x, y, z); a first line of
    /// names is a CSV header whose magnetometer columns are then read.
    pub fn read(&mut self, line: &str) -> Line {
        let read = self.parse(line);
        if let (Line::Sample(_), Some(now)) = (&read, self.current) {
            self.seen = match self.seen {
                None => Some(now),
                Some(k) if k == now => Some(k),
                Some(_) => Some(LiveFormat::Auto),
            };
        }
        read
    }

    fn parse(&mut self, line: &str) -> Line {
        let line = line.trim_matches(|c: char| c.is_whitespace() || c == '\u{feff}');
        if line.is_empty() || line.starts_with('#') {
            return Line::Nothing;
        }
        let tagged = |tag: &str| line.strip_prefix(tag);
        let format = self.format.unwrap_or(if line.starts_with("Raw:") {
            LiveFormat::Raw
        } else if line.starts_with("Uni:") {
            LiveFormat::Uni
        } else if self.columns.is_some() {
            LiveFormat::Csv
        } else {
            LiveFormat::Xyz
        });
        self.current = Some(format);
        let numbers = |text: &str| -> Result<Vec<f64>, String> {
            text.split([',', ';', '\t', ' '])
                .filter(|f| !f.is_empty())
                .map(|f| f.trim().parse::<f64>().map_err(|_| format!("'{f}' is not a number")))
                .collect()
        };
        let finite = |v: Vector3<f64>| {
            if v.iter().all(|x| x.is_finite()) {
                Line::Sample(v)
            } else {
                Line::Bad("a reading is NaN or infinite".into())
            }
        };
        match format {
            LiveFormat::Raw | LiveFormat::Uni => {
                let (tag, scale) = if format == LiveFormat::Raw { ("Raw:", 0.1) } else { ("Uni:", 1.0) };
                let Some(rest) = tagged(tag) else {
                    return Line::Bad(format!("not a {tag} line"));
                };
                match numbers(rest) {
                    Ok(v) if v.len() == 9 => finite(Vector3::new(v[6], v[7], v[8]) * scale),
                    Ok(v) => Line::Bad(format!("{tag} takes 9 fields, got {}", v.len())),
                    Err(e) => Line::Bad(e),
                }
            }
            LiveFormat::Csv | LiveFormat::Xyz | LiveFormat::Auto => {
                let fields: Vec<&str> = line.split([',', ';', '\t', ' ']).filter(|f| !f.is_empty()).collect();
                if let Some(cols) = self.columns {
                    let get =
                        |i: usize| fields.get(i).and_then(|f| f.trim().trim_matches('"').parse::<f64>().ok());
                    return match (get(cols[0]), get(cols[1]), get(cols[2])) {
                        (Some(x), Some(y), Some(z)) => finite(Vector3::new(x, y, z)),
                        _ => Line::Bad("the magnetometer's columns are not numbers here".into()),
                    };
                }
                match numbers(line) {
                    Ok(v) if v.len() >= 3 => {
                        finite(Vector3::new(v[v.len() - 3], v[v.len() - 2], v[v.len() - 1]))
                    }
                    Ok(v) => Line::Bad(format!("a reading takes 3 numbers, got {}", v.len())),
                    Err(_) if fields.len() >= 3 && self.format != Some(LiveFormat::Xyz) => {
                        let names: Vec<String> =
                            fields.iter().map(|f| f.trim().trim_matches('"').to_string()).collect();
                        match crate::input::named_columns(&names) {
                            Some(cols) => {
                                self.columns = Some(cols);
                                Line::Header
                            }
                            None => Line::Bad("a header without magnetometer x, y, z columns".into()),
                        }
                    }
                    Err(e) => Line::Bad(e),
                }
            }
        }
    }
}

/// One refit, for scripts.
#[derive(Serialize)]
struct Update {
    samples: u64,
    kept: usize,
    bad_lines: u64,
    rate_hz: f64,
    verdict: magfit::judge::Verdict,
    predicted_error: Option<f64>,
    coverage: f64,
    progress: f64,
    /// The one instruction that helps most now.
    next: String,
    reasons: Vec<String>,
    offset: Option<[f64; 3]>,
    matrix: Option<[[f64; 3]; 3]>,
    field: Option<f64>,
}

pub fn run(args: &LiveArgs) -> Result<(String, u8), CliError> {
    let options = StreamOptions {
        capacity: args.capacity,
        refit_every: args.refit_every,
        judge: super::judge_options(&args.judge, args.field)?,
    };
    if args.capacity < 100 || args.refit_every == 0 {
        return Err(CliError::input("--capacity", None, "at least 100, and --refit-every at least 1".into()));
    }
    let mut back: Option<Box<dyn serialport::SerialPort>> = None;
    let (name, mut input, port): (String, Box<dyn BufRead>, bool) = match (&args.port, args.source.as_deref())
    {
        (Some(path), _) => {
            // Short timeouts: a quiet board is waited for, not an error.
            let p = serialport::new(path, args.baud)
                .timeout(Duration::from_millis(200))
                .open()
                .map_err(|e| CliError::input(path, None, format!("cannot open the serial port: {e}")))?;
            if args.send.is_some() {
                back = Some(p.try_clone().map_err(|e| CliError::input(path, None, e.to_string()))?);
            }
            (path.clone(), Box::new(std::io::BufReader::new(p)), true)
        }
        (None, Some("-") | None) => ("<stdin>".into(), Box::new(std::io::stdin().lock()), false),
        (None, Some(file)) => {
            let f = std::fs::File::open(file).map_err(|e| CliError::input(file, None, e.to_string()))?;
            (file.to_string(), Box::new(std::io::BufReader::new(f)), false)
        }
    };
    let mut record = match &args.record {
        Some(p) => Some(
            std::fs::File::create(p)
                .map_err(|e| CliError::input(&p.display().to_string(), None, e.to_string()))?,
        ),
        None => None,
    };
    let json = args.format == LiveOutput::JsonLines || !std::io::stdout().is_terminal();
    let mut stream = Stream::new(options);
    let mut reader = LineReader::new(Some(args.line_format));
    let (mut bad, mut number) = (0u64, 0usize);
    let mut first_bad: Option<String> = None;
    let started = Instant::now();
    let mut out = std::io::stdout().lock();
    let mut line = String::new();
    let mut ended: Option<String> = None;
    loop {
        // A line cut by a timeout stays in `line` and is completed by the next read.
        if line.ends_with('\n') {
            line.clear();
        }
        let read = match input.read_line(&mut line) {
            Ok(n) => n,
            Err(e)
                if port
                    && matches!(e.kind(), std::io::ErrorKind::TimedOut | std::io::ErrorKind::WouldBlock) =>
            {
                continue;
            }
            Err(e) if port => {
                ended = Some(format!("the port went away after {number} lines ({e})"));
                break;
            }
            Err(e) => return Err(CliError::input(&name, Some(number + 1), e.to_string())),
        };
        if read == 0 {
            if args.follow {
                std::thread::sleep(Duration::from_millis(100));
                continue;
            }
            if port {
                ended = Some(format!("the port went away after {number} lines"));
            }
            break;
        }
        if port && !line.ends_with('\n') {
            continue;
        }
        number += 1;
        if let Some(r) = &mut record {
            // Every line as it came, flushed: a pulled cable loses nothing.
            let _ = r.write_all(line.as_bytes()).and_then(|_| r.flush());
        }
        match reader.read(&line) {
            Line::Sample(h) => {
                if stream.push(h) == Pushed::Refitted {
                    let update = update(&stream, bad, started.elapsed());
                    let text = if json {
                        serde_json::to_string(&update).expect("plain data serialises")
                    } else {
                        human(&update)
                    };
                    if writeln!(out, "{text}").and_then(|_| out.flush()).is_err() {
                        break;
                    }
                    if args.auto_stop && stream.settled() {
                        break;
                    }
                }
            }
            Line::Bad(why) => {
                bad += 1;
                first_bad.get_or_insert_with(|| format!("line {number}: {why}"));
            }
            Line::Header | Line::Nothing => {}
        }
    }
    if let Some(first) = &first_bad {
        eprintln!("magfit: warning: {name}: {bad} lines were not readings (first: {first})");
    }
    // The end: a last judgement of what is kept, saved as `fit -o` writes it.
    let Some(judgement) = stream.refit().cloned() else {
        return Err(CliError::input(
            &name,
            None,
            format!("only {} readings: too few to calibrate", stream.kept().len()),
        ));
    };
    if let (Some(path), Ok(fit)) = (&args.output, &judgement.fit) {
        let report = FitReport::new(&name, &["x", "y", "z"].map(String::from), "live", fit, &judgement);
        let text = match super::fit::format_of(path) {
            crate::args::FitFormat::C => report.c_header(),
            crate::args::FitFormat::Rust => report.rust_source(),
            _ => report.json(),
        };
        super::write_file(path, &text)?;
    }
    // Back to the board, in µT: MotionCal's lines are the only ones whose units are known.
    if let (Some(port), Ok(fit)) = (back.as_mut(), &judgement.fit) {
        if !matches!(reader.units(), Some(Units::Microtesla)) {
            return Err(CliError::input(
                &name,
                None,
                "--send motioncal needs Raw: or Uni: lines (µT)".into(),
            ));
        }
        if ended.is_none() {
            let packet = crate::motioncal::packet(&fit.calibration);
            port.write_all(&packet)
                .and_then(|_| port.flush())
                .map_err(|e| CliError::input(&name, None, format!("cannot send the calibration: {e}")))?;
            eprintln!("magfit: sent the calibration to {name} (MotionCal's packet)");
        }
    }
    if let Some(why) = ended {
        let kept = match (&args.record, &args.output) {
            (Some(_), Some(_)) => " (the recording and the last calibration are kept)",
            (Some(_), None) => " (the recording is kept)",
            (None, Some(_)) => " (the last calibration is kept)",
            (None, None) => "",
        };
        return Err(CliError::input(&name, None, format!("{why}{kept}")));
    }
    let last = update(&stream, bad, started.elapsed());
    let summary = if json { String::new() } else { format!("{}\n", human(&last)) };
    Ok((summary, if stream.accepted() { EXIT_OK } else { EXIT_REJECT }))
}

fn update(stream: &Stream, bad: u64, elapsed: Duration) -> Update {
    let j = stream.status();
    let cal = stream.calibration();
    let next = match j {
        Some(_) if stream.settled() => "good enough: stop".to_string(),
        Some(j) if j.verdict == magfit::judge::Verdict::Accept => match j.missing_directions.first() {
            Some(m) => format!("accepted, not yet settled: {}", m.advice),
            None => "accepted, not yet settled: keep turning a moment".to_string(),
        },
        Some(j) => j
            .missing_directions
            .first()
            .map(|m| m.advice.clone())
            .or_else(|| j.reasons.first().cloned())
            .unwrap_or_default(),
        None => "keep turning".to_string(),
    };
    Update {
        samples: stream.pushed(),
        kept: stream.kept().len(),
        bad_lines: bad,
        rate_hz: stream.pushed() as f64 / elapsed.as_secs_f64().max(1e-9),
        verdict: j.map_or(magfit::judge::Verdict::Reject, |j| j.verdict),
        predicted_error: j.and_then(|j| j.predicted_error),
        coverage: j.map_or(0.0, |j| j.coverage),
        progress: stream.progress(),
        next,
        reasons: j.map_or_else(Vec::new, |j| j.reasons.clone()),
        offset: cal.map(|c| [c.offset.x, c.offset.y, c.offset.z]),
        matrix: cal.map(|c| std::array::from_fn(|r| std::array::from_fn(|k| c.matrix[(r, k)]))),
        field: cal.map(|c| c.field),
    }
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
