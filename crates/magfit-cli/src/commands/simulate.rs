use crate::args::SimulateArgs;
use crate::error::CliError;
use magfit::nalgebra::{Matrix3, Vector3};
use magfit::sim::{non_orthogonality, random_distortion, Coverage, DistortionParts, Random, Simulation};
use magfit::{Calibration, Distortion};
use serde::Serialize;

/// The `--truth` document.
#[derive(Serialize)]
struct Truth {
    field: f64,
    inclination_deg: f64,
    noise: f64,
    samples: usize,
    seed: u64,
    coverage: String,
    offset: [f64; 3],
    soft_iron: [[f64; 3]; 3],
    non_orthogonality: [[f64; 3]; 3],
    /// The whole distortion, raw = field · distortion · u + offset.
    distortion: Distortion,
    /// The calibration that undoes it exactly.
    calibration: Calibration,
}

fn rows(m: &Matrix3<f64>) -> [[f64; 3]; 3] {
    std::array::from_fn(|r| std::array::from_fn(|c| m[(r, c)]))
}

pub fn run(args: &SimulateArgs) -> Result<String, CliError> {
    let bad = |flag: &str, m: String| CliError::input(flag, None, m);
    let coverage: Coverage = args.coverage.parse().map_err(|m: &str| bad("--coverage", m.to_string()))?;
    if !(args.field.is_finite() && args.field > 0.0) {
        return Err(bad("--field", "must be a positive number".into()));
    }
    if !(args.noise.is_finite() && args.noise >= 0.0) {
        return Err(bad("--noise", "must be zero or positive".into()));
    }
    if args.samples == 0 {
        return Err(bad("--samples", "must be at least 1".into()));
    }
    // The distortion draws from its own stream so that it does not change with N.
    let mut parts = if args.random_distortion {
        random_distortion(&mut Random::new(args.seed ^ 0x6d61_6766_6974), args.field)
    } else {
        DistortionParts::none()
    };
    if let Some(o) = args.offset {
        parts.offset = Vector3::from(o);
    }
    if let Some([xx, yy, zz, xy, xz, yz]) = args.soft_iron {
        let k = Matrix3::new(xx, xy, xz, xy, yy, yz, xz, yz, zz);
        if Calibration::new(Vector3::zeros(), k, 1.0).is_err() {
            return Err(bad("--soft-iron", "must be symmetric positive definite".into()));
        }
        parts.soft_iron = k;
    }
    if let Some([a, b, c]) = args.non_orthogonality {
        if [a, b, c].iter().any(|x| x.abs() >= 45.0) {
            return Err(bad("--non-orthogonality", "angles must be under 45 degrees".into()));
        }
        parts.non_orthogonality = non_orthogonality(a, b, c);
    }
    let sim = Simulation {
        field: args.field,
        inclination_deg: args.inclination,
        parts,
        noise: args.noise,
        samples: args.samples,
        coverage,
        seed: args.seed,
    };
    let out = sim.run();
    if let Some(path) = &args.truth {
        let truth = Truth {
            field: args.field,
            inclination_deg: args.inclination,
            noise: args.noise,
            samples: args.samples,
            seed: args.seed,
            coverage: args.coverage.clone(),
            offset: parts.offset.into(),
            soft_iron: rows(&parts.soft_iron),
            non_orthogonality: rows(&parts.non_orthogonality),
            distortion: out.distortion,
            calibration: out.calibration,
        };
        let json = serde_json::to_string_pretty(&truth).expect("plain data serialises") + "\n";
        super::write_file(path, &json)?;
    }
    // Seven significant digits of the field, like a real sensor's resolution and far finer
    // than any noise worth simulating.
    let decimals = (6 - args.field.log10().floor() as i32).clamp(0, 17) as usize;
    super::stream(args.output.as_deref(), |w| {
        writeln!(w, "x,y,z")?;
        for h in &out.samples {
            writeln!(w, "{:.*},{:.*},{:.*}", decimals, h.x, decimals, h.y, decimals, h.z)?;
        }
        Ok(())
    })?;
    Ok(String::new())
}
