use crate::args::CleanArgs;
use crate::error::CliError;
use crate::input;

/// Writes the inliers' rows as read (or every row with an `outlier` column); what was
/// found goes to standard error, one line per kind.
pub fn run(args: &CleanArgs) -> Result<String, CliError> {
    let columns = super::columns(&args.input)?;
    let path = args.input.file.as_str();
    // The rows are written back as they are, so the text is kept (a file is read once; a
    // flight log as the table of its readings).
    let (source, text) = input::read_text(path)?;
    let samples = input::parse_with(&text[..], source.clone(), columns.as_ref(), args.input.skip_bad_lines)?;
    // Of several magnetometers, the one `--instance` names.
    let mut samples =
        super::one_of_several(&text, samples, path, args.input.instance, args.input.skip_bad_lines)?;
    // The pipeline's robust fit, as `fit` makes it (with a time column, its rests thinned).
    let options = magfit::Options {
        judge: magfit::judge::JudgeOptions { field: args.known.field, ..Default::default() },
        inlier_flags: true,
        ..Default::default()
    };
    let n = samples.points.len();
    let calibrated = super::calibrate_keeping(&mut samples, path, &Default::default(), &options, true)?;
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
    for f in &outliers.faults {
        eprintln!("{source}: {f}");
    }
    let dropped = inliers.iter().filter(|&&k| !k).count();
    eprintln!("{source}: {dropped} of {n} samples left out");
    if samples.layout.shape != magfit_io::shapes::Shape::Table {
        // Lines of another shape (or one magnetometer's rows): written as the rows read.
        return write_rows(args, &text, &samples, &kind);
    }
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

/// The rows the reader read (rewritten into a table), under its header, each kept or
/// flagged by `kind`.
fn write_rows(
    args: &CleanArgs,
    text: &[u8],
    samples: &input::Samples,
    kind: &[&str],
) -> Result<String, CliError> {
    let delimiter = samples.layout.delimiter.unwrap_or(' ').to_string();
    super::stream(args.output.as_deref(), |out| {
        if let Some(h) = &samples.layout.header {
            let h = h.join(&delimiter);
            if args.flag {
                writeln!(out, "{h}{delimiter}outlier")?;
            } else {
                writeln!(out, "{h}")?;
            }
        }
        for (row, k) in input::data_rows(text, samples).zip(kind) {
            if args.flag {
                writeln!(out, "{row}{delimiter}{k}")?;
            } else if k.is_empty() {
                writeln!(out, "{row}")?;
            }
        }
        Ok(())
    })?;
    Ok(String::new())
}
