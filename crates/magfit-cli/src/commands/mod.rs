//! One module per subcommand: parse nothing, compute nothing; call the library and print.

pub mod apply;
pub mod clean;
pub mod evaluate;
pub mod experiment;
pub mod fit;
pub mod judge;
pub mod live;
pub mod quick;
pub mod reference;
pub mod report;
pub mod simulate;
pub mod stopping;
pub mod tune;

use crate::args::InputArgs;
use crate::error::CliError;
use magfit_analysis::{Input, Notice};
use std::path::Path;
use std::sync::Arc;

pub use magfit_analysis::reading::rotation;
pub use magfit_analysis::site::site;

/// The input an argument names, its notes printed on standard error once however often it
/// is read (each magnetometer of several reads it again), a large file read with a
/// progress bar.
pub fn input(args: &InputArgs) -> Input {
    let notify = Arc::new(|notice: &Notice| {
        static SEEN: std::sync::Mutex<Vec<String>> = std::sync::Mutex::new(Vec::new());
        let line = match notice {
            Notice::Note { source, text } => format!("magfit: note: {source}: {text}"),
            // Warnings are said each time.
            Notice::Warning(text) => return eprintln!("magfit: warning: {text}"),
        };
        let mut seen = SEEN.lock().unwrap_or_else(|e| e.into_inner());
        if !seen.contains(&line) {
            eprintln!("{line}");
            seen.push(line);
        }
    });
    let progress: magfit_analysis::reading::Progress =
        Arc::new(|file, size| Box::new(crate::terminal::byte_progress(size, "reading").wrap_read(file)));
    Input {
        source: magfit_io::Source::from_arg(&args.file),
        flags: args.flags.clone(),
        notify,
        progress: Some(progress),
    }
}

/// Stream lines to `path`, or to standard output when there is none, through a buffer:
/// large outputs are never held whole in memory. A closed pipe (`| head`) ends quietly.
pub fn stream(
    path: Option<&Path>,
    write: impl FnOnce(&mut dyn std::io::Write) -> std::io::Result<()>,
) -> Result<(), CliError> {
    use std::io::Write;
    let name = path.map_or("<stdout>".to_string(), |p| p.display().to_string());
    let fail = |e: std::io::Error| CliError::input(&name, None, format!("cannot write: {e}"));
    let result = match path {
        Some(p) => {
            let file = std::fs::File::create(p).map_err(fail)?;
            let mut out = std::io::BufWriter::with_capacity(1 << 16, file);
            write(&mut out).and_then(|_| out.flush())
        }
        None => {
            let mut out = std::io::BufWriter::with_capacity(1 << 16, std::io::stdout().lock());
            write(&mut out).and_then(|_| out.flush())
        }
    };
    match result {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe && path.is_none() => Ok(()),
        other => other.map_err(fail),
    }
}

/// Write `text` to `path`, naming the file in the error.
pub fn write_file(path: &Path, text: &str) -> Result<(), CliError> {
    std::fs::write(path, text)
        .map_err(|e| CliError::input(&path.display().to_string(), None, format!("cannot write: {e}")))
}

/// A file's text, naming it in the error (`what` says what it should be).
pub fn read_file(path: &Path, what: &str) -> Result<(String, String), CliError> {
    let name = path.display().to_string();
    let text = std::fs::read_to_string(path)
        .map_err(|e| CliError::input(&name, None, format!("cannot read{what}: {e}")))?;
    Ok((name, text))
}
/// Run `one` on `first` and each of `more`, on all cores, and join the outputs in the
/// order given; a file that fails is one line (JSON `{"source", "error"}` in JSON lines,
/// else a `magfit: error:` line on standard error) and the others go on. The exit code is
/// 2 when any failed.
pub fn many_files(
    first: &InputArgs,
    more: &[String],
    json_lines: bool,
    one: impl Fn(&InputArgs) -> Result<String, CliError> + Sync,
) -> (String, u8) {
    use rayon::prelude::*;
    let files: Vec<&str> =
        std::iter::once(first.file.as_str()).chain(more.iter().map(String::as_str)).collect();
    let results: Vec<(String, Result<String, CliError>)> = files
        .par_iter()
        .map(|f| {
            let input = InputArgs { file: f.to_string(), ..first.clone() };
            let source = if *f == "-" { "<stdin>".to_string() } else { f.to_string() };
            (source, one(&input))
        })
        .collect();
    let mut out = String::new();
    let mut code = crate::error::EXIT_OK;
    for (k, (source, r)) in results.into_iter().enumerate() {
        match r {
            Ok(text) => {
                if k > 0 && !json_lines {
                    out.push('\n');
                }
                out.push_str(&text);
            }
            Err(e) => {
                code = crate::error::EXIT_ERROR;
                let label = crate::terminal::stderr_paint("magfit: error:", crate::terminal::Colour::Red);
                eprintln!("{label} {e}");
                if json_lines {
                    #[derive(serde::Serialize)]
                    struct Failed<'a> {
                        source: &'a str,
                        error: String,
                    }
                    let line = Failed { source: &source, error: e.to_string() };
                    out.push_str(&(serde_json::to_string(&line).expect("plain data serialises") + "\n"));
                }
            }
        }
    }
    (out, code)
}
