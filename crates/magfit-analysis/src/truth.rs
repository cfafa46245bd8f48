//! A simulated truth (`magfit simulate --truth`) to hold a calibration against: the
//! full-sphere vector error ε (`magfit::vector_error`) and the heading error it means.

use crate::Error as CliError;

/// A simulated truth (`magfit simulate --truth`): the distortion and the inclination it
/// was simulated at, named by its file.
#[derive(Debug, Clone)]
pub struct Truth {
    pub name: String,
    pub distortion: magfit::Distortion,
    pub inclination_deg: f64,
}

impl Truth {
    /// A truth document's text, `name` naming it in errors.
    pub fn parse(name: &str, text: &str) -> Result<Truth, CliError> {
        let doc: serde_json::Value = serde_json::from_str(text)
            .map_err(|e| CliError::input(name, Some(e.line()), format!("not a truth file: {e}")))?;
        let distortion: magfit::Distortion = serde_json::from_value(doc["distortion"].clone())
            .map_err(|e| CliError::input(name, None, format!("not a truth file (its distortion): {e}")))?;
        let inclination_deg = doc["inclination_deg"].as_f64().unwrap_or(0.0);
        Ok(Truth { name: name.to_string(), distortion, inclination_deg })
    }

    /// `vs truth`: the calibration's ε against it and the heading error it means.
    pub fn line(&self, calibration: &magfit::Calibration) -> String {
        let e = magfit::vector_error(calibration, &self.distortion);
        // A vector error ε tilts the horizontal field by about ε / cos(inclination) radians.
        let inclination = self.inclination_deg;
        let heading = (e / inclination.to_radians().cos().abs().max(1e-3)).to_degrees();
        format!(
            "vs truth  ε {} against {}: about {heading:.2}° of heading at its inclination of {inclination}°\n",
            magfit_io::output::pct(e),
            self.name
        )
    }
}
