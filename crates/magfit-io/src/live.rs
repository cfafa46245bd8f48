//! A live calibration session, shared by every front end (`magfit live`'s terminal and its
//! JSON lines, a browser page compiled to WebAssembly, Python): how a line of the stream
//! becomes a sample ([`LineReader`]: MotionCal's `Raw:` and `Uni:` lines, plain numbers, a
//! CSV with a header naming its columns, or the other shapes `fit` reads — label–value
//! lines, JSON lines, a serial monitor's time stamps: [`crate::shapes`]), the samples fed to
//! the core's [`magfit::stream::Stream`] ([`Session`]), the one instruction that helps most
//! now, when to stop, and what each refit shows ([`Update`]).
//!
//! No clock is read here (`std::time::Instant` panics on `wasm32-unknown-unknown`): the
//! caller passes the time, seconds since any start of its own, where a rate is computed.

use crate::output::{pct, sig, verdict_word};
use magfit::judge::coverage::{axis_label, MissingDirection};
use magfit::judge::Verdict;
use magfit::nalgebra::Vector3;
use magfit::stream::{Pushed, Stream, StreamOptions};
use serde::Serialize;

/// How the lines of a stream hold their readings.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LineFormat {
    /// Told by each line.
    Auto,
    /// MotionCal's `Raw:ax,ay,az,gx,gy,gz,mx,my,mz`, integer counts, 0.1 µT per count.
    Raw,
    /// MotionCal's `Uni:…`, the magnetometer in µT.
    Uni,
    /// Numbers, the last three the reading.
    Xyz,
    /// CSV under a header naming the magnetometer's columns.
    Csv,
}

/// How a line becomes a sample.
#[derive(Debug, Clone, Default)]
pub struct LineReader {
    format: Option<LineFormat>,
    /// Columns named by a CSV header.
    columns: Option<[usize; 3]>,
    /// The format of the readings so far (`Auto` once they were of several), and of the
    /// line being read.
    seen: Option<LineFormat>,
    current: Option<LineFormat>,
    /// A shape told by the first such line, and the magnetometer's columns of its rows.
    shape: Option<(crate::shapes::Shape, Option<[usize; 3]>)>,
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
    /// A line of a shape other than plain numbers or a CSV ([`crate::shapes`]), once
    /// such a line has been seen (`None`: not one).
    fn shaped(&mut self, line: &str) -> Option<Line> {
        use crate::shapes::{self, Shape};
        if self.shape.is_none() && self.format.is_none() {
            let shape = shapes::detect(&[line]);
            if matches!(shape, Shape::Table | Shape::MotionCal) {
                return None;
            }
            let columns = shape.header().and_then(|h| crate::input::named_columns(&h));
            // Labels that name no magnetometer (a sketch's accelerometer line): wait for
            // the line that does.
            if matches!(shape, Shape::Labelled(_)) && columns.is_none() {
                return Some(Line::Nothing);
            }
            self.shape = Some((shape, columns));
        }
        let (shape, columns) = self.shape.as_ref()?;
        // A line of another label set (a sketch's accelerometer line) is not a reading.
        let Some(row) = shape.rewrite(line) else { return Some(Line::Nothing) };
        let v: Vec<f64> = row.split([',', ';', '\t', ' ']).filter_map(|f| f.trim().parse().ok()).collect();
        let pick = match columns {
            Some(c) => c.iter().map(|&i| v.get(i).copied()).collect::<Option<Vec<f64>>>(),
            // Numbers after a time stamp: the reading last, as for plain lines.
            None if v.len() >= 3 => Some(v[v.len() - 3..].to_vec()),
            None => None,
        };
        Some(match pick {
            Some(p) if p.iter().all(|x| x.is_finite()) => Line::Sample(Vector3::new(p[0], p[1], p[2])),
            Some(_) => Line::Bad("a reading is NaN or infinite".into()),
            None if columns.is_none() && shape.header().is_some() => {
                Line::Bad("these lines name no magnetometer x, y, z".into())
            }
            None => Line::Nothing,
        })
    }

    /// A reader of `format` (`None`: told by each line).
    pub fn new(format: Option<LineFormat>) -> Self {
        LineReader {
            format: format.filter(|f| *f != LineFormat::Auto),
            columns: None,
            seen: None,
            current: None,
            shape: None,
        }
    }

    /// Whether the readings so far are known to be in µT: every one came from MotionCal's
    /// lines (the only ones whose units are known).
    pub fn microtesla(&self) -> bool {
        matches!(self.seen, Some(LineFormat::Raw | LineFormat::Uni))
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
                Some(_) => Some(LineFormat::Auto),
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
            LineFormat::Raw
        } else if line.starts_with("Uni:") {
            LineFormat::Uni
        } else if self.columns.is_some() {
            LineFormat::Csv
        } else {
            LineFormat::Xyz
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
            LineFormat::Raw | LineFormat::Uni => {
                let (tag, scale) = if format == LineFormat::Raw { ("Raw:", 0.1) } else { ("Uni:", 1.0) };
                let Some(rest) = tagged(tag) else {
                    return Line::Bad(format!("not a {tag} line"));
                };
                match numbers(rest) {
                    Ok(v) if v.len() == 9 => finite(Vector3::new(v[6], v[7], v[8]) * scale),
                    Ok(v) => Line::Bad(format!("{tag} takes 9 fields, got {}", v.len())),
                    Err(e) => Line::Bad(e),
                }
            }
            LineFormat::Csv | LineFormat::Xyz | LineFormat::Auto => {
                let fields: Vec<&str> = line.split([',', ';', '\t', ' ']).filter(|f| !f.is_empty()).collect();
                if let Some(cols) = self.columns {
                    let get =
                        |i: usize| fields.get(i).and_then(|f| f.trim().trim_matches('"').parse::<f64>().ok());
                    return match (get(cols[0]), get(cols[1]), get(cols[2])) {
                        (Some(x), Some(y), Some(z)) => finite(Vector3::new(x, y, z)),
                        _ => Line::Bad("the magnetometer's columns are not numbers here".into()),
                    };
                }
                if let Some(read) = self.shaped(line) {
                    return read;
                }
                match numbers(line) {
                    Ok(v) if v.len() >= 3 => {
                        finite(Vector3::new(v[v.len() - 3], v[v.len() - 2], v[v.len() - 1]))
                    }
                    Ok(v) => Line::Bad(format!("a reading takes 3 numbers, got {}", v.len())),
                    Err(_) if fields.len() >= 3 && self.format != Some(LineFormat::Xyz) => {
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

/// One refit, for scripts (one JSON line each, [`Update::json`]) and for the screen.
#[derive(Serialize, Clone, Debug, PartialEq)]
pub struct Update {
    /// Samples pushed since the start (or the last reset).
    pub samples: u64,
    /// Samples the stream keeps.
    pub kept: usize,
    /// Lines that were not readings.
    pub bad_lines: u64,
    /// Samples per second since the start (or the last reset).
    pub rate_hz: f64,
    /// The latest judgement's verdict (reject before the first).
    pub verdict: Verdict,
    /// Its predicted error.
    pub predicted_error: Option<f64>,
    /// Its coverage of the sphere of directions.
    pub coverage: f64,
    /// RMS of |calibrated| / field − 1.
    pub residual_rms: Option<f64>,
    /// How far along the stopping rule is, 0 to 1.
    pub progress: f64,
    /// Whether it is good enough to stop.
    pub settled: bool,
    /// The one instruction that helps most now.
    pub next: String,
    /// Why the judgement is what it is.
    pub reasons: Vec<String>,
    /// The calibration's offset.
    pub offset: Option<[f64; 3]>,
    /// The calibration's matrix, rows.
    pub matrix: Option<[[f64; 3]; 3]>,
    /// The calibration's field.
    pub field: Option<f64>,
}

impl Update {
    /// The update as one line of JSON (without the newline).
    pub fn json(&self) -> String {
        serde_json::to_string(self).expect("plain data serialises")
    }

    /// One line for people: count, coverage, prediction, verdict, progress, what to do.
    pub fn summary(&self) -> String {
        let filled = (self.progress * 20.0).round() as usize;
        format!(
            "{:>7} samples  coverage {:>3.0} %  predicted {:>9}  {}  [{}{}]  {}{}",
            self.samples,
            self.coverage * 100.0,
            self.predicted_error.map_or("-".into(), pct),
            verdict_word(self.verdict),
            "#".repeat(filled),
            "-".repeat(20 - filled.min(20)),
            self.next,
            self.field.map_or(String::new(), |f| format!("  (field {})", sig(f)))
        )
    }
}

/// A calibration session: the stream, how lines are read, and what was seen.
#[derive(Debug, Clone)]
pub struct Session {
    stream: Stream,
    reader: LineReader,
    bad: u64,
    first_bad: Option<String>,
    lines: usize,
    /// When it started (or was reset), the caller's seconds.
    started: f64,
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
    /// A session of a stream with `options`, reading lines with `reader`, started at `now`
    /// (seconds, on the caller's clock).
    pub fn new(options: StreamOptions, reader: LineReader, now: f64) -> Self {
        Session {
            stream: Stream::new(options),
            reader,
            bad: 0,
            first_bad: None,
            lines: 0,
            started: now,
            paused: false,
            last: None,
            aim: None,
        }
    }

    /// Read one line; `true` when the stream refitted.
    pub fn line(&mut self, line: &str) -> bool {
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

    /// Whether `--auto-stop` ends the session now: the stopping rule says it is good
    /// enough ([`Stream::settled`]).
    pub fn done(&self) -> bool {
        self.stream.settled()
    }

    /// Start again at `now`: nothing kept, the clock reset (the line format stays known).
    pub fn reset(&mut self, now: f64) {
        self.stream.reset();
        self.started = now;
        self.last = None;
        self.aim = None;
    }

    /// The stream: its calibration, judgement and kept samples.
    pub fn stream(&self) -> &Stream {
        &self.stream
    }

    /// The judgement of everything read, refitted when samples came since the last refit
    /// (`None`: too few to calibrate) — what a session ends with.
    pub fn up_to_date(&mut self) -> Option<&magfit::judge::Judgement> {
        self.stream.up_to_date()
    }

    /// How lines are read (and what they were so far).
    pub fn reader(&self) -> &LineReader {
        &self.reader
    }

    /// Lines that were not readings.
    pub fn bad_lines(&self) -> u64 {
        self.bad
    }

    /// The first line that was not a reading: its number and why.
    pub fn first_bad(&self) -> Option<&str> {
        self.first_bad.as_deref()
    }

    /// Whether samples are read but not pushed.
    pub fn paused(&self) -> bool {
        self.paused
    }

    /// Pause, or go on.
    pub fn set_paused(&mut self, paused: bool) {
        self.paused = paused;
    }

    /// The missing direction to name: the one named before while it is still missing,
    /// else the largest.
    fn missing(&self) -> Option<&MissingDirection> {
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

    /// Samples per second from the start (or the last reset) to `now`.
    pub fn rate(&self, now: f64) -> f64 {
        self.stream.pushed() as f64 / (now - self.started).max(1e-9)
    }

    /// The calibrated direction of the latest sample.
    pub fn direction(&self) -> Option<Vector3<f64>> {
        let d = self.stream.calibration()?.apply(&self.last?);
        (d.norm() > 0.0).then(|| d.normalize())
    }

    /// What the session shows at `now`: the judgement, the calibration, and the one
    /// instruction that helps most — the axis to point along the Earth's field while a
    /// direction is missing.
    pub fn update(&self, now: f64) -> Update {
        let stream = &self.stream;
        let j = stream.status();
        let cal = stream.calibration();
        let missing = j.map_or(1.0, |j| 1.0 - j.coverage);
        // Short, for a person turning a board: the axis to point, and what is missing.
        let still = |m: &MissingDirection| {
            format!(
                "point the {} axis along the Earth's field — {:.0} % of the sphere still missing",
                axis_label(&m.direction),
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
            rate_hz: self.rate(now),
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shapes_fit_reads_are_read_live_too() {
        let mut r = LineReader::new(None);
        assert_eq!(r.read("Accel X: 0.1 Y: 0.2 Z: 9.8"), Line::Nothing);
        assert_eq!(r.read("Mag X: 20 Y: -5 Z: 40"), Line::Sample(Vector3::new(20.0, -5.0, 40.0)));
        assert_eq!(r.read("Mag X: 21 Y: -4 Z: 41"), Line::Sample(Vector3::new(21.0, -4.0, 41.0)));
        let mut r = LineReader::new(None);
        assert_eq!(r.read(r#"{"t": 1, "mag": [1, 2, 3]}"#), Line::Sample(Vector3::new(1.0, 2.0, 3.0)));
        let mut r = LineReader::new(None);
        assert_eq!(
            r.read("12:34:56.789 -> 552,-854,3761"),
            Line::Sample(Vector3::new(552.0, -854.0, 3761.0))
        );
        // Plain lines and MotionCal's are read as before.
        let mut r = LineReader::new(None);
        assert_eq!(r.read("1,2,3"), Line::Sample(Vector3::new(1.0, 2.0, 3.0)));
        assert_eq!(r.read("Uni:0,0,9.8,0,0,0,10,20,30"), Line::Sample(Vector3::new(10.0, 20.0, 30.0)));
    }

    /// A simulated hand-held walk, printed as a board prints it at 50 Hz, read line by line
    /// with a synthetic clock: the session settles and stops before the stream ends, with a
    /// calibration close to the truth, and its rate is the board's.
    #[test]
    fn a_simulated_walk_stops_itself() {
        use magfit_lab::sim::Coverage;
        let (samples, truth) = magfit_lab::stopping::stream_samples(Coverage::Walk, 3);
        let mut session = Session::new(StreamOptions::default(), LineReader::new(None), 10.0);
        let mut stopped = None;
        for (k, h) in samples.iter().enumerate() {
            let now = 10.0 + (k + 1) as f64 / 50.0;
            let line = magfit_lab::simulate::stream_line(h, magfit_lab::simulate::StreamLine::Raw);
            if session.line(&line) {
                let update = session.update(now);
                assert!(update.json().starts_with("{\"samples\":"));
                if session.done() {
                    stopped = Some((k + 1, update));
                    break;
                }
            }
        }
        let (at, update) = stopped.expect("the walk settles");
        assert!(at < samples.len(), "stopped at {at} of {}", samples.len());
        assert!(update.settled && update.verdict == Verdict::Accept);
        assert_eq!(update.next, "good enough: stop");
        assert!((update.rate_hz - 50.0).abs() < 1e-6, "rate {}", update.rate_hz);
        assert!(session.reader().microtesla(), "Raw: lines are in µT");
        // Raw: lines round to 0.1 µT: the calibration is the truth's within that.
        let cal = session.stream().calibration().expect("a calibration");
        let error = magfit::vector_error(&cal, &truth);
        assert!(error < 0.05, "ε {error}");
    }

    #[test]
    fn bad_lines_are_counted_and_the_first_named() {
        let mut session = Session::new(StreamOptions::default(), LineReader::new(Some(LineFormat::Raw)), 0.0);
        assert!(!session.line("1,2,3"));
        assert!(!session.line("Raw:1,2"));
        assert_eq!(session.bad_lines(), 2);
        assert_eq!(session.first_bad(), Some("line 1: not a Raw: line"));
        assert!(!session.reader().microtesla());
        let update = session.update(1.0);
        assert_eq!((update.samples, update.next.as_str()), (0, "keep turning"));
    }
}
