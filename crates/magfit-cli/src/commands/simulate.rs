//! `magfit simulate`: the flags to [`magfit_lab::simulate`], the site's field looked up, and
//! the truth, the table or the stream written.

use crate::args::{GlitchArg, SimulateArgs, StreamLines};
use crate::error::CliError;
use magfit_lab::sim::Glitch;
use magfit_lab::simulate::{simulate, SimulateOptions, StreamLine};

pub fn run(a: &SimulateArgs) -> Result<String, CliError> {
    // A site gives the field (µT), its inclination and declination.
    let wmm = super::site(&a.site)?.map(|w| w.field);
    let (field, inclination) =
        wmm.as_ref().map_or((a.field, a.inclination), |w| (w.field_nt / 1000.0, w.inclination_deg));
    let glitch = a.glitch.map(|g| match g {
        GlitchArg::Zeros => Glitch::Zeros,
        GlitchArg::Stuck => Glitch::Stuck,
        GlitchArg::Overflow => Glitch::Overflow,
    });
    let o = SimulateOptions {
        field,
        inclination,
        glitch,
        declination_deg: wmm.map(|w| w.declination_deg),
        offset: a.offset,
        soft_iron: a.soft_iron,
        non_orthogonality: a.non_orthogonality,
        random_distortion: a.random_distortion,
        noise: a.noise,
        samples: a.samples,
        seed: a.seed,
        coverage: a.coverage.clone(),
        outliers: a.outliers,
        glitch_share: a.glitch_share,
        disturbance: a.disturbance.clone(),
        saturate: a.saturate,
        drift: a.drift,
        correlation: a.correlation,
        wander: a.wander,
        wander_time: a.wander_time,
        misfit: a.misfit,
        quantum: a.quantum,
        accelerometer: a.accelerometer,
        misalignment: a.misalignment,
        axes: a.axes.clone(),
        acc_noise: a.acc_noise,
        drive: a.drive,
        tilt: a.tilt,
        attitude: a.attitude,
        motor_field: a.motor_field,
        course_noise: a.course_noise,
    };
    let simulated = simulate(&o)?;
    if let Some(path) = &a.truth {
        super::write_file(path, &simulated.truth)?;
    }
    // A drive writes its table even with --stream.
    if a.stream && !simulated.drive {
        let line = match a.line_format {
            StreamLines::Raw => StreamLine::Raw,
            StreamLines::Uni => StreamLine::Uni,
            StreamLines::Csv => StreamLine::Csv,
        };
        simulated.stream(line, a.rate, &mut std::io::stdout().lock())?;
    } else {
        super::stream(a.output.as_deref(), |w| simulated.write_table(w))?;
    }
    Ok(String::new())
}
