use crate::args::ApplyArgs;
use crate::error::CliError;
use crate::input;
use crate::output::calibrated_row;
use magfit::Calibration;

pub fn run(args: &ApplyArgs) -> Result<String, CliError> {
    let name = args.calibration.display().to_string();
    let text = std::fs::read_to_string(&args.calibration)
        .map_err(|e| CliError::input(&name, None, format!("cannot read calibration: {e}")))?;
    let cal: Calibration = serde_json::from_str(&text)
        .map_err(|e| CliError::input(&name, Some(e.line()), format!("not a calibration: {e}")))?;
    let columns = super::columns(&args.input)?;
    let samples = input::read(&args.input.file, columns.as_ref())?;
    let mut out = String::with_capacity(samples.points.len() * 64 + 32);
    out.push_str("x,y,z,magnitude\n");
    for p in &samples.points {
        calibrated_row(&mut out, &cal, p);
    }
    if let Some(path) = &args.output {
        super::write_file(path, &out)?;
        return Ok(String::new());
    }
    Ok(out)
}
