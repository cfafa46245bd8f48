//! A live calibration from a board's serial lines: `magfit live`'s session
//! ([`magfit_io::live::Session`]) fed one line at a time, with the page's clock.
//!
//! It stops by the same rule as `magfit live --auto-stop` ([`Session::done`], checked
//! after each refit) and ends with the document `magfit live -o cal.json` writes.

use magfit::stream::StreamOptions;
use magfit_io::live::{LineFormat, LineReader, Session};
use magfit_io::output::FitReport;
use serde::{Deserialize, Serialize};
use wasm_bindgen::prelude::*;

/// What `magfit live` is asked besides its source: the line format, the judgement's limit
/// and a known field (the command line's names).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(default)]
pub struct LiveOptions {
    /// auto, raw, uni, xyz or csv.
    pub line_format: Option<String>,
    #[serde(flatten)]
    pub known: magfit_analysis::options::KnownField,
    #[serde(flatten)]
    pub judge: magfit_analysis::options::JudgeFlags,
}

/// The calibrated readings and the directions still missing, for the page's sphere.
#[derive(Serialize)]
struct Missing {
    direction: [f64; 3],
    fraction: f64,
    advice: String,
}

/// A live session.
#[wasm_bindgen]
pub struct Live {
    session: Session,
    /// Whether the last line refitted and the rule says stop.
    done: bool,
}

impl Live {
    /// A session under `options`, started at `now` (seconds on the page's clock).
    pub fn with_options(options: &LiveOptions, now: f64) -> Result<Self, String> {
        let format = match options.line_format.as_deref().unwrap_or("auto") {
            "auto" => LineFormat::Auto,
            "raw" => LineFormat::Raw,
            "uni" => LineFormat::Uni,
            "xyz" => LineFormat::Xyz,
            "csv" => LineFormat::Csv,
            other => return Err(format!("no such line format: {other} (auto, raw, uni, xyz or csv)")),
        };
        // A browser is a computer: every sample kept, as `magfit live` keeps them.
        let stream = StreamOptions {
            capacity: magfit::stream::HOST_CAPACITY,
            judge: options.judge.options(options.known),
            ..StreamOptions::default()
        };
        Ok(Live { session: Session::new(stream, LineReader::new(Some(format)), now), done: false })
    }

    /// Read one line; `true` when the stream refitted (then `--auto-stop`'s rule is asked).
    pub fn read_line(&mut self, line: &str) -> bool {
        let refitted = self.session.line(line);
        if refitted && self.session.done() {
            self.done = true;
        }
        refitted
    }

    /// The document `magfit live -o cal.json` saves: the judgement of everything read.
    pub fn calibration_json(&mut self, name: &str) -> Result<String, String> {
        let kept = self.session.stream().kept().len();
        let judgement =
            self.session.up_to_date().ok_or_else(|| format!("only {kept} readings: too few to calibrate"))?;
        let fit = judgement.fit.as_ref().map_err(|e| e.to_string())?;
        Ok(FitReport::new(name, &["x", "y", "z"].map(String::from), "live", fit, judgement).json())
    }

    /// MotionCal's packet of the calibration (`magfit live --send motioncal`).
    pub fn motioncal_packet(&mut self) -> Result<Vec<u8>, String> {
        if !self.session.reader().microtesla() {
            return Err("MotionCal's packet needs Raw: or Uni: lines (µT)".into());
        }
        let judgement = self.session.up_to_date().ok_or("too few readings to calibrate")?;
        let fit = judgement.fit.as_ref().map_err(|e| e.to_string())?;
        Ok(magfit_io::motioncal::packet(&fit.calibration).to_vec())
    }
}

#[wasm_bindgen]
impl Live {
    /// A session under `options` (JSON), started at `now` seconds.
    #[wasm_bindgen(constructor)]
    pub fn new(options: &str, now: f64) -> Result<Live, JsError> {
        let options: LiveOptions =
            serde_json::from_str(options).map_err(|e| crate::js_error(format!("options: {e}")))?;
        Live::with_options(&options, now).map_err(crate::js_error)
    }

    /// Read one line; `true` when the stream refitted.
    pub fn line(&mut self, line: &str) -> bool {
        self.read_line(line)
    }

    /// Whether `magfit live --auto-stop` would stop now.
    pub fn done(&self) -> bool {
        self.done
    }

    /// What the session shows at `now`: `magfit live --format json-lines`'s line.
    pub fn update(&self, now: f64) -> String {
        self.session.update(now).json()
    }

    /// Lines that were not readings, and the first of them.
    #[wasm_bindgen(js_name = badLines)]
    pub fn bad_lines(&self) -> u64 {
        self.session.bad_lines()
    }

    #[wasm_bindgen(js_name = firstBad)]
    pub fn first_bad(&self) -> Option<String> {
        self.session.first_bad().map(str::to_string)
    }

    /// The kept readings, raw, `x, y, z` interleaved.
    pub fn raw(&self) -> Vec<f32> {
        self.session.stream().kept().iter().flat_map(|p| [p.x as f32, p.y as f32, p.z as f32]).collect()
    }

    /// The kept readings under the latest calibration (empty before the first).
    pub fn calibrated(&self) -> Vec<f32> {
        let Some(c) = self.session.stream().calibration() else { return Vec::new() };
        self.session
            .stream()
            .kept()
            .iter()
            .flat_map(|p| {
                let v = c.apply(p);
                [v.x as f32, v.y as f32, v.z as f32]
            })
            .collect()
    }

    /// The directions the latest judgement finds missing, JSON.
    pub fn missing(&self) -> String {
        let missing: Vec<Missing> = self
            .session
            .stream()
            .status()
            .map(|j| {
                j.missing_directions
                    .iter()
                    .map(|m| Missing {
                        direction: [m.direction.x, m.direction.y, m.direction.z],
                        fraction: m.fraction,
                        advice: m.advice.clone(),
                    })
                    .collect()
            })
            .unwrap_or_default();
        serde_json::to_string(&missing).expect("plain data serialises")
    }

    /// `magfit live -o cal.json`'s document.
    #[wasm_bindgen(js_name = calibrationJson)]
    pub fn calibration(&mut self, name: &str) -> Result<String, JsError> {
        self.calibration_json(name).map_err(crate::js_error)
    }

    /// MotionCal's packet (68 bytes).
    pub fn motioncal(&mut self) -> Result<Vec<u8>, JsError> {
        self.motioncal_packet().map_err(crate::js_error)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn garbage_lines_are_counted_not_fatal() {
        let mut live = Live::with_options(&LiveOptions::default(), 0.0).expect("a session");
        live.read_line("Raw:0,0,0,0,0,0,100,200,300");
        live.read_line("\u{fffd}\u{fffd}garbage");
        assert_eq!(live.session.bad_lines(), 1);
        assert!(live.calibration_json("port").is_err());
    }

    #[test]
    fn an_unknown_line_format_is_named() {
        let options = LiveOptions { line_format: Some("bin".into()), ..Default::default() };
        assert!(Live::with_options(&options, 0.0).err().expect("an error").contains("bin"));
    }
}
