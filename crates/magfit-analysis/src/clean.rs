//! `clean`: the robust fit's glitches, spikes and disturbed stretches left out of a
//! recording, its rows written back as they were read (or every row, flagged).

use crate::reading::Input;
use crate::Error as CliError;
use magfit_io::input;
use std::io::Write;

/// A recording with what the robust fit left out marked, ready to be written.
pub struct Cleaned {
    text: Vec<u8>,
    samples: input::Samples,
    /// Per sample: empty for an inlier, else the kind of fault.
    kind: Vec<&'static str>,
    /// Every row, with an `outlier` column, instead of the inliers'.
    flag: bool,
    /// What was found, one line per kind, and how many were left out.
    pub found: Vec<String>,
}

/// Clean `file`: the robust fit `fit` makes (with `field` the field's strength, when
/// known); `flag` writes every row flagged.
pub fn clean(file: &Input, field: Option<f64>, flag: bool) -> Result<Cleaned, CliError> {
    let columns = crate::reading::columns(&file.flags)?;
    let path = &file.source;
    // The rows are written back as they are, so the text is kept (a file is read once; a
    // flight log as the table of its readings).
    let source = path.name();
    let text = path.text()?;
    let samples = input::parse_with(&text[..], source.clone(), columns.as_ref(), file.flags.skip_bad_lines)?;
    // Of several magnetometers, the one `--instance` names.
    let mut samples =
        crate::reading::one_of_several(&text, samples, path, file.flags.instance, file.flags.skip_bad_lines)?;
    // The pipeline's robust fit, as `fit` makes it (with a time column, its rests thinned).
    let options = magfit::Options {
        judge: magfit::judge::JudgeOptions { field, ..Default::default() },
        inlier_flags: true,
        ..Default::default()
    };
    let n = samples.points.len();
    let calibrated =
        crate::reading::calibrate_keeping(&mut samples, path, &Default::default(), &options, true)?;
    let (Some(outliers), Some(inliers)) = (&calibrated.judgement.outliers, &calibrated.inliers) else {
        let why = calibrated.fit().err().map_or_else(|| "no robust fit".to_string(), |e| e.to_string());
        return Err(CliError::input(&source, None, why));
    };
    let mut kind = vec![""; n];
    for f in &outliers.faults {
        for &(a, b) in &f.ranges {
            for k in kind.iter_mut().take(b.min(n)).skip(a) {
                if k.is_empty() {
                    *k = f.kind.name();
                }
            }
        }
    }
    for (k, &keep) in kind.iter_mut().zip(inliers) {
        if !keep && k.is_empty() {
            *k = "outlier";
        }
        if keep {
            *k = "";
        }
    }
    let mut found: Vec<String> = outliers.faults.iter().map(|f| format!("{source}: {f}")).collect();
    let dropped = inliers.iter().filter(|&&k| !k).count();
    found.push(format!("{source}: {dropped} of {n} samples left out"));
    Ok(Cleaned { text, samples, kind, flag, found })
}

impl Cleaned {
    /// The rows: the inliers' as read, or every row with an `outlier` column.
    pub fn write(&self, out: &mut dyn Write) -> std::io::Result<()> {
        let (samples, kind, flag) = (&self.samples, &self.kind, self.flag);
        if samples.layout.shape != magfit_io::shapes::Shape::Table {
            // Lines of another shape (or one magnetometer's rows): written as the rows read.
            return write_rows(out, flag, &self.text, samples, kind);
        }
        let text = String::from_utf8_lossy(&self.text);
        let mut row = 0;
        let mut header = true;
        for line in text.lines() {
            let content = line.split('#').next().unwrap_or("").trim().trim_start_matches('\u{feff}');
            if content.is_empty() {
                continue;
            }
            let first = content.split([',', ';', '\t', ' ']).next().unwrap_or("").trim().trim_matches('"');
            if header && first.parse::<f64>().is_err() {
                if flag {
                    writeln!(out, "{line},outlier")?;
                } else {
                    writeln!(out, "{line}")?;
                }
                continue;
            }
            header = false;
            let Some(k) = kind.get(row) else { break };
            row += 1;
            if flag {
                writeln!(out, "{line},{k}")?;
            } else if k.is_empty() {
                writeln!(out, "{line}")?;
            }
        }
        Ok(())
    }
}

/// The rows the reader read (rewritten into a table), under its header, each kept or
/// flagged by `kind`.
fn write_rows(
    out: &mut dyn Write,
    flag: bool,
    text: &[u8],
    samples: &input::Samples,
    kind: &[&str],
) -> std::io::Result<()> {
    let delimiter = samples.layout.delimiter.unwrap_or(' ').to_string();
    {
        if let Some(h) = &samples.layout.header {
            let h = h.join(&delimiter);
            if flag {
                writeln!(out, "{h}{delimiter}outlier")?;
            } else {
                writeln!(out, "{h}")?;
            }
        }
        for (row, k) in input::data_rows(text, samples).zip(kind) {
            if flag {
                writeln!(out, "{row}{delimiter}{k}")?;
            } else if k.is_empty() {
                writeln!(out, "{row}")?;
            }
        }
        Ok(())
    }
}
