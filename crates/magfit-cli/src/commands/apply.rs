use crate::args::ApplyArgs;
use crate::error::CliError;
use crate::input;
use magfit::Calibration;

pub fn run(args: &ApplyArgs) -> Result<String, CliError> {
    let name = args.calibration.display().to_string();
    let text = std::fs::read_to_string(&args.calibration)
        .map_err(|e| CliError::input(&name, None, format!("cannot read calibration: {e}")))?;
    let cal: Calibration = serde_json::from_str(&text)
        .map_err(|e| CliError::input(&name, Some(e.line()), format!("not a calibration: {e}")))?;
    let columns = super::columns(&args.input)?;
    let samples = input::read(&args.input.file, columns.as_ref())?;
    super::stream(args.output.as_deref(), |out| {
        writeln!(out, "x,y,z,magnitude")?;
        for p in &samples.points {
            let c = cal.apply(p);
            writeln!(out, "{},{},{},{}", c.x, c.y, c.z, c.norm())?;
        }
        Ok(())
    })?;
    Ok(String::new())
}
