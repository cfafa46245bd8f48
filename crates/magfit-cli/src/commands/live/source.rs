//! Where the lines come from. A thread reads them — from a serial port, standard input, a
//! file, or a file another program appends to — writes each to the recording as it comes
//! (flushed, so a crash or a pulled cable loses nothing) and hands it on over a channel,
//! so that the screen and the keys never wait for the board.

use crate::error::CliError;
use std::io::{BufRead, Write};
use std::sync::mpsc::{channel, Receiver, Sender};
use std::time::Duration;

/// What the reading thread says.
#[derive(Debug)]
pub enum Event {
    /// One complete line (its end of line included when it had one).
    Line(String),
    /// The input ended.
    End(Ending),
}

/// How the input ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Ending {
    /// The end of a file or of standard input.
    Finished,
    /// The serial port went away (a pulled cable, a reset board), and why.
    Gone(String),
    /// A read failed at this line.
    Failed { line: usize, why: String },
}

/// How a front end ended.
pub enum Stop {
    /// The user quit, or `--auto-stop` stopped.
    Quit,
    /// The input ended.
    Input(Ending),
}

/// An opened input.
pub struct Source {
    /// What to call it in messages.
    pub name: String,
    input: Box<dyn BufRead + Send>,
    port: bool,
    follow: bool,
    /// The port again, for writing back to the board.
    pub back: Option<Box<dyn serialport::SerialPort>>,
}

impl Source {
    /// Open a serial port (`back` also when the calibration is to be sent to it).
    pub fn port(path: &str, baud: u32, back: bool) -> Result<Source, CliError> {
        // Short timeouts: a quiet board is waited for, not an error.
        let p = serialport::new(path, baud)
            .timeout(Duration::from_millis(200))
            .open()
            .map_err(|e| CliError::input(path, None, format!("cannot open the serial port: {e}")))?;
        let back = match back {
            true => Some(p.try_clone().map_err(|e| CliError::input(path, None, e.to_string()))?),
            false => None,
        };
        Ok(Source {
            name: path.into(),
            input: Box::new(std::io::BufReader::new(p)),
            port: true,
            follow: false,
            back,
        })
    }

    /// Standard input (`None` or `-`), or a file, followed as it grows when `follow`.
    pub fn file(path: Option<&str>, follow: bool) -> Result<Source, CliError> {
        let (name, input): (String, Box<dyn BufRead + Send>) = match path {
            None | Some("-") => ("<stdin>".into(), Box::new(std::io::BufReader::new(std::io::stdin()))),
            Some(file) => {
                let f = std::fs::File::open(file).map_err(|e| CliError::input(file, None, e.to_string()))?;
                (file.to_string(), Box::new(std::io::BufReader::new(f)))
            }
        };
        Ok(Source { name, input, port: false, follow, back: None })
    }

    /// Start reading on a thread of its own; every line also goes to `record`.
    pub fn spawn(self, record: Option<std::fs::File>) -> Receiver<Event> {
        let (tx, rx) = channel();
        let Source { input, port, follow, .. } = self;
        std::thread::spawn(move || read(input, port, follow, record, &tx));
        rx
    }
}

fn read(
    mut input: Box<dyn BufRead + Send>,
    port: bool,
    follow: bool,
    mut record: Option<std::fs::File>,
    tx: &Sender<Event>,
) {
    // Bytes, not text: a wrong baud rate's noise is a bad line, and is recorded as it came.
    let mut line = Vec::new();
    let mut number = 0usize;
    let ending = loop {
        // A line cut by a timeout stays in `line` and is completed by the next read.
        if line.ends_with(b"\n") {
            line.clear();
        }
        let read = match input.read_until(b'\n', &mut line) {
            Ok(n) => n,
            Err(e)
                if port
                    && matches!(e.kind(), std::io::ErrorKind::TimedOut | std::io::ErrorKind::WouldBlock) =>
            {
                continue;
            }
            Err(e) if port => break Ending::Gone(format!("the port went away after {number} lines ({e})")),
            Err(e) => break Ending::Failed { line: number + 1, why: e.to_string() },
        };
        if read == 0 {
            if follow {
                std::thread::sleep(Duration::from_millis(100));
                continue;
            }
            break if port {
                Ending::Gone(format!("the port went away after {number} lines"))
            } else {
                Ending::Finished
            };
        }
        if port && !line.ends_with(b"\n") {
            continue;
        }
        number += 1;
        if let Some(r) = &mut record {
            let _ = r.write_all(&line).and_then(|_| r.flush());
        }
        if tx.send(Event::Line(String::from_utf8_lossy(&line).into_owned())).is_err() {
            return;
        }
    };
    let _ = tx.send(Event::End(ending));
}
