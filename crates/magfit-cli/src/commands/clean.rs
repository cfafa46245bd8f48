use crate::args::CleanArgs;
use crate::error::CliError;
use crate::input;
use magfit::fit::robust::{fit_robust, RobustOptions};
use magfit::FitOptions;
use std::io::Read;

/// Writes the inliers' rows as read (or every row with an `outlier` column); what was
/// found goes to standard error, one line per kind.
pub fn run(args: &CleanArgs) -> Result<String, CliError> {
    let columns = super::columns(&args.input)?;
    let path = args.input.file.as_str();
    let source = if path == "-" { "<stdin>".to_string() } else { path.to_string() };
    // The rows are written back as they are, so the text is kept (a file is read once).
    let mut text = Vec::new();
    let read = if path == "-" {
        std::io::stdin().lock().read_to_end(&mut text)
    } else {
        std::fs::File::open(path).and_then(|mut f| f.read_to_end(&mut text))
    };
    read.map_err(|e| CliError::input(&source, None, format!("cannot read: {e}")))?;
    let samples = input::parse_with(&text[..], source.clone(), columns.as_ref(), args.input.skip_bad_lines)?;
    let robust = fit_robust(
        &samples.points,
        &FitOptions { field: args.known.field, ..FitOptions::default() },
        &RobustOptions::default(),
    )
    .map_err(|e| CliError::input(&source, None, e.to_string()))?;
    let mut kind = vec![""; samples.points.len()];
    for f in &robust.faults {
        for &(a, b) in &f.ranges {
            for k in &mut kind[a..b] {
                if k.is_empty() {
                    *k = f.kind.name();
                }
            }
        }
    }
    for (k, &keep) in kind.iter_mut().zip(&robust.inliers) {
        if !keep && k.is_empty() {
            *k = "outlier";
        }
        if keep {
            *k = "";
        }
    }
    for f in &robust.faults {
        eprintln!("{source}: {f}");
    }
    eprintln!("{source}: {} of {} samples left out", robust.dropped(), samples.points.len());
    let text = String::from_utf8_lossy(&text);
    super::stream(args.output.as_deref(), |out| {
        let mut row = 0;
        let mut header = true;
        for line in text.lines() {
            let content = line.split('#').next().unwrap_or("").trim().trim_start_matches('\u{feff}');
            if content.is_empty() {
                continue;
            }
            let first = content.split([',', ';', '\t', ' ']).next().unwrap_or("").trim().trim_matches('"');
            if header && first.parse::<f64>().is_err() {
                if args.flag {
                    writeln!(out, "{line},outlier")?;
                } else {
                    writeln!(out, "{line}")?;
                }
                continue;
            }
            header = false;
            let Some(k) = kind.get(row) else { break };
            row += 1;
            if args.flag {
                writeln!(out, "{line},{k}")?;
            } else if k.is_empty() {
                writeln!(out, "{line}")?;
            }
        }
        Ok(())
    })?;
    Ok(String::new())
}
