//! A recording dropped on the page: its bytes, filled in pieces as the browser reads the
//! file, and the answer of [`magfit_analysis::fit()`] to them under the page's options.
//!
//! The bytes are allocated once at the file's size and filled in place, so that a large
//! log costs its size and one piece, not twice its size.

use magfit_analysis::fit::Answer;
use magfit_analysis::options::{FitFormat, Options};
use magfit_analysis::{Input, Notice};
use magfit_io::input::Instance;
use magfit_io::Source;
use serde::Serialize;
use std::sync::{Arc, Mutex};
use wasm_bindgen::prelude::*;

/// A file's bytes under its name, and the last answer.
#[wasm_bindgen]
pub struct Recording {
    name: String,
    bytes: Arc<[u8]>,
    filled: usize,
    answered: Option<Answered>,
}

/// An answer and what it was asked.
struct Answered {
    options: Options,
    answer: Answer,
    /// Each magnetometer's readings (raw) and calibrated readings, `x, y, z` interleaved.
    raw: Vec<Vec<f32>>,
    calibrated: Vec<Vec<f32>>,
    times: Vec<Option<Vec<f64>>>,
}

/// What the page shows of an answer (besides the readings, handed over as typed arrays).
#[derive(Serialize)]
pub struct View {
    pub source: String,
    /// The path taken: sphere, vehicle, attitude, oriented or several.
    pub path: &'static str,
    /// `magfit fit --format json`'s document (JSON lines for several magnetometers).
    pub json: String,
    /// `magfit fit`'s text.
    pub text: String,
    /// What reading noticed (a flight log's summary), and warnings.
    pub notes: Vec<String>,
    /// The log's own position (mean latitude, longitude, altitude), when it has one.
    pub position: Option<[f64; 3]>,
    /// Its name for the time column, when it has one.
    pub time_column: Option<String>,
    pub magnetometers: Vec<MagnetometerView>,
}

/// One magnetometer's part of the answer.
#[derive(Serialize)]
pub struct MagnetometerView {
    pub instance: usize,
    pub label: String,
    /// The path its answer took.
    pub path: Option<&'static str>,
    /// Its JSON document (`magfit fit --instance N --format json`), parsed.
    pub document: Option<serde_json::Value>,
    /// Why it has no answer.
    pub error: Option<String>,
    /// The heading error the predicted error means, as `magfit fit`'s text says it.
    pub heading_error: Option<String>,
    pub samples: usize,
}

impl Recording {
    /// An empty recording of `size` bytes, to be filled by [`Recording::fill`].
    pub fn with_size(name: &str, size: usize) -> Self {
        // Collected from an iterator of known length: one allocation, no copy.
        let bytes: Arc<[u8]> = std::iter::repeat_n(0u8, size).collect();
        Recording { name: name.to_string(), bytes, filled: 0, answered: None }
    }

    /// The next piece of the file.
    pub fn fill(&mut self, piece: &[u8]) -> Result<(), String> {
        let end = self.filled + piece.len();
        let bytes = Arc::get_mut(&mut self.bytes).ok_or("the file is being read already")?;
        if end > bytes.len() {
            return Err(format!("{}: more bytes than the file's size ({})", self.name, bytes.len()));
        }
        bytes[self.filled..end].copy_from_slice(piece);
        self.filled = end;
        self.answered = None;
        Ok(())
    }

    fn input(&self, options: &Options, notes: Option<Arc<Mutex<Vec<String>>>>) -> Input {
        let mut input = Input::new(
            Source::Bytes { name: self.name.clone(), bytes: self.bytes.clone() },
            options.input.clone(),
        );
        if let Some(notes) = notes {
            input.notify = Arc::new(move |notice: &Notice| {
                let line = match notice {
                    Notice::Note { source, text } => format!("note: {source}: {text}"),
                    Notice::Warning(text) => format!("warning: {text}"),
                };
                let mut notes = notes.lock().expect("not poisoned");
                if !notes.contains(&line) {
                    notes.push(line);
                }
            });
        }
        input
    }

    /// `magfit fit` of the file under `options` (the command line's names, JSON): the
    /// view the page shows; the answer is kept for the downloads.
    pub fn analyse_options(&mut self, options: Options) -> Result<View, String> {
        if self.filled != self.bytes.len() {
            return Err(format!(
                "{}: only {} of {} bytes were read",
                self.name,
                self.filled,
                self.bytes.len()
            ));
        }
        let notes = Arc::new(Mutex::new(Vec::new()));
        let input = self.input(&options, Some(notes.clone()));
        let answer = magfit_analysis::fit(&input, &options).map_err(|e| e.to_string())?;
        let recording = magfit_analysis::recording::read(&input).ok();
        let mut raw = Vec::new();
        let mut calibrated = Vec::new();
        let mut times = Vec::new();
        let mut magnetometers = Vec::new();
        let each: Vec<(Option<&Instance>, Result<&Answer, String>)> = match &answer {
            Answer::Several { each, .. } => {
                each.iter().map(|(i, a)| (Some(i), a.as_ref().map_err(|e| e.to_string()))).collect()
            }
            one => vec![(None, Ok(one))],
        };
        for (instance, one) in each {
            let number = instance.map_or(options.input.instance.unwrap_or(0), |i| i.number);
            // The readings as the analysis read them: the recording's, else read again.
            let from_recording = recording.as_ref().and_then(|r| match instance {
                Some(i) => r.magnetometers.iter().find(|m| m.instance == i.number),
                None => r.magnetometers.first(),
            });
            let readings: Vec<[f64; 3]> = match from_recording {
                Some(m) => m.readings.clone(),
                None => {
                    magfit_analysis::reading::read_input(&input.with_instance(instance.map(|i| i.number)))
                        .map(|s| s.points.iter().map(|p| [p.x, p.y, p.z]).collect())
                        .unwrap_or_default()
                }
            };
            let calibration = one.as_ref().ok().and_then(|a| calibration_of(a));
            raw.push(readings.iter().flat_map(|p| p.map(|v| v as f32)).collect());
            calibrated.push(match &calibration {
                Some(c) => readings
                    .iter()
                    .flat_map(|p| {
                        let v = c.apply(&magfit::nalgebra::Vector3::from(*p));
                        [v.x as f32, v.y as f32, v.z as f32]
                    })
                    .collect(),
                None => Vec::new(),
            });
            // The time column is read beside the first magnetometer's rows.
            times.push(
                recording
                    .as_ref()
                    .and_then(|r| r.time.as_ref())
                    .filter(|(_, t)| t.len() == readings.len())
                    .map(|(_, t)| t.clone()),
            );
            let heading_error = one.as_ref().ok().and_then(|a| heading_of(a));
            let (document, error, path) = match one {
                Ok(a) => match a.render(FitFormat::Json) {
                    Ok(json) => (serde_json::from_str(&json).ok(), None, Some(a.path())),
                    Err(e) => (None, Some(e.to_string()), Some(a.path())),
                },
                Err(e) => (None, Some(e), None),
            };
            magnetometers.push(MagnetometerView {
                instance: number,
                label: instance.map_or_else(|| "magnetometer".to_string(), |i| i.label.clone()),
                path,
                document,
                error,
                heading_error,
                samples: readings.len(),
            });
        }
        let position = recording.as_ref().and_then(|r| r.position.as_ref()).and_then(|p| mean_position(p));
        let time_column = recording.as_ref().and_then(|r| r.time.as_ref()).map(|(n, _)| n.clone());
        let view = View {
            source: self.name.clone(),
            path: answer.path(),
            json: answer.json().map_err(|e| e.to_string())?,
            text: answer.text().unwrap_or_else(|e| format!("magfit: error: {e}\n")),
            notes: notes.lock().expect("not poisoned").clone(),
            position,
            time_column,
            magnetometers,
        };
        self.answered = Some(Answered { options, answer, raw, calibrated, times });
        Ok(view)
    }

    fn answered(&self) -> Result<&Answered, String> {
        self.answered.as_ref().ok_or_else(|| "no answer yet: analyse the file first".to_string())
    }

    /// The answer of one magnetometer (`None`: the whole).
    fn answer_of(&self, instance: Option<usize>) -> Result<&Answer, String> {
        let answer = &self.answered()?.answer;
        match (answer, instance) {
            (Answer::Several { each, .. }, Some(n)) => each
                .iter()
                .find(|(i, _)| i.number == n)
                .ok_or_else(|| format!("no magnetometer {n}"))?
                .1
                .as_ref()
                .map_err(|e| e.to_string()),
            (a, _) => Ok(a),
        }
    }

    /// The answer in a `magfit fit --format` (`text`, `json`, `c`, `ardupilot`, …).
    pub fn render_format(&self, format: &str, instance: Option<usize>) -> Result<String, String> {
        let format = fit_format(format)?;
        let answer = self.answer_of(instance)?;
        match (answer, format) {
            // `magfit fit`'s JSON: a document, or a line per magnetometer.
            (a, FitFormat::Json) => a.json(),
            (a, f) => a.render(f),
        }
        .map_err(|e| e.to_string())
    }

    /// MotionCal's calibration packet of one magnetometer, converted to µT (the packet's
    /// unit) from the units the input is in.
    pub fn motioncal_packet(&self, instance: Option<usize>) -> Result<Vec<u8>, String> {
        let answer = self.answer_of(instance)?;
        if let Answer::Several { each, .. } = answer {
            return Err(format!("{} magnetometers: MotionCal's packet takes one", each.len()));
        }
        let gauss = match answer {
            Answer::Sphere(a) => magfit_analysis::fit::gauss_of(a.units),
            Answer::Vehicle { units, .. } => magfit_analysis::fit::gauss_of(*units),
            Answer::Attitude { gauss, .. } => Ok(*gauss),
            _ => Err(magfit_io::Error::input(
                "--orientation",
                None,
                "MotionCal's packet is of a sphere fit".into(),
            )),
        }
        .map_err(|e| {
            e.to_string().replace("ArduPilot's, PX4's and ROS's parameters", "MotionCal's packet (µT)")
        })?;
        let c = calibration_of(answer).ok_or("no calibration")?;
        // µT per input unit; the matrix has no unit.
        let k = gauss / 0.01;
        let in_ut = magfit::Calibration { offset: c.offset * k, matrix: c.matrix, field: c.field * k };
        Ok(magfit_io::motioncal::packet(&in_ut).to_vec())
    }

    /// `magfit report`'s HTML page, under the options of the last answer.
    pub fn report_html(&self, instance: Option<usize>) -> Result<String, String> {
        let options = &self.answered()?.options;
        let input = self.input(options, None);
        let input = match instance {
            Some(n) => input.with_instance(Some(n)),
            None => input,
        };
        magfit_analysis::report::report(&input, options).map(|r| r.html).map_err(|e| e.to_string())
    }
}

/// The calibration an answer holds (none for several magnetometers).
pub fn calibration_of(answer: &Answer) -> Option<magfit::Calibration> {
    let (offset, matrix, field) = match answer {
        Answer::Sphere(a) => (a.report.offset, a.report.matrix, a.report.field),
        Answer::Vehicle { report, .. } => (report.offset, report.matrix, report.field),
        Answer::Attitude { report, .. } => (report.offset, report.matrix, report.field),
        Answer::Oriented(report) => (report.offset, report.matrix, report.field),
        Answer::Several { .. } => return None,
    };
    Some(magfit::Calibration {
        offset: offset.into(),
        matrix: magfit::nalgebra::Matrix3::from_fn(|r, c| matrix[r][c]),
        field,
    })
}

/// The heading error an answer predicts, in the words of `magfit fit`'s text.
fn heading_of(answer: &Answer) -> Option<String> {
    match answer {
        Answer::Sphere(a) => a.report.predicted_error.map(|e| {
            let text = magfit_io::output::heading_text(e, a.report.inclination);
            text.trim().trim_start_matches('(').trim_end_matches(')').to_string()
        }),
        Answer::Vehicle { report, .. } => {
            Some(format!("{:.2}° of heading", report.predicted_heading_error_deg))
        }
        Answer::Attitude { report, .. } => {
            Some(format!("{:.2}° of heading", report.predicted_heading_error_deg))
        }
        _ => None,
    }
}

/// A `magfit fit --format` by its name.
fn fit_format(name: &str) -> Result<FitFormat, String> {
    serde_json::from_value(serde_json::Value::String(name.to_string()))
        .map_err(|_| format!("no such format: {name}"))
}

/// The mean of the finite positions.
fn mean_position(positions: &[[f64; 3]]) -> Option<[f64; 3]> {
    let finite: Vec<&[f64; 3]> = positions.iter().filter(|p| p[0].is_finite() && p[1].is_finite()).collect();
    if finite.is_empty() {
        return None;
    }
    let n = finite.len() as f64;
    let mean = |k: usize| finite.iter().map(|p| if p[k].is_finite() { p[k] } else { 0.0 }).sum::<f64>() / n;
    Some([mean(0), mean(1), mean(2)])
}

/// The page's options: the command line's names, as JSON.
pub fn options_of(json: &str) -> Result<Options, String> {
    serde_json::from_str(json).map_err(|e| format!("options: {e}"))
}

#[wasm_bindgen]
impl Recording {
    /// A recording named `name` (what messages call it) of `size` bytes.
    #[wasm_bindgen(constructor)]
    pub fn new(name: &str, size: usize) -> Recording {
        Recording::with_size(name, size)
    }

    /// Append the next piece of the file.
    pub fn push(&mut self, piece: &[u8]) -> Result<(), JsError> {
        self.fill(piece).map_err(crate::js_error)
    }

    /// Analyse the file under `options` (JSON): the view, as JSON.
    pub fn analyse(&mut self, options: &str) -> Result<String, JsError> {
        let view = options_of(options).and_then(|o| self.analyse_options(o)).map_err(crate::js_error)?;
        Ok(serde_json::to_string(&view).expect("plain data serialises"))
    }

    /// `magfit fit --format json` of the file under `options`, and nothing else (no view,
    /// no readings kept): the analysis alone, for a caller that wants only the document.
    pub fn json(&self, options: &str) -> Result<String, JsError> {
        let options = options_of(options).map_err(crate::js_error)?;
        let answer = magfit_analysis::fit(&self.input(&options, None), &options).map_err(crate::js_error)?;
        answer.json().map_err(crate::js_error)
    }

    /// The last answer in a `magfit fit --format`; `instance` < 0: every magnetometer.
    pub fn render(&self, format: &str, instance: i32) -> Result<String, JsError> {
        self.render_format(format, which(instance)).map_err(crate::js_error)
    }

    /// MotionCal's packet (68 bytes) of one magnetometer.
    pub fn motioncal(&self, instance: i32) -> Result<Vec<u8>, JsError> {
        self.motioncal_packet(which(instance)).map_err(crate::js_error)
    }

    /// `magfit report`'s HTML.
    pub fn report(&self, instance: i32) -> Result<String, JsError> {
        self.report_html(which(instance)).map_err(crate::js_error)
    }

    /// The `k`th magnetometer's raw readings, `x, y, z` interleaved.
    pub fn raw(&self, k: usize) -> Vec<f32> {
        self.answered.as_ref().and_then(|a| a.raw.get(k).cloned()).unwrap_or_default()
    }

    /// The `k`th magnetometer's calibrated readings (empty without a calibration).
    pub fn calibrated(&self, k: usize) -> Vec<f32> {
        self.answered.as_ref().and_then(|a| a.calibrated.get(k).cloned()).unwrap_or_default()
    }

    /// The `k`th magnetometer's times, seconds (empty without a time column).
    pub fn times(&self, k: usize) -> Vec<f64> {
        self.answered.as_ref().and_then(|a| a.times.get(k).cloned().flatten()).unwrap_or_default()
    }
}

fn which(instance: i32) -> Option<usize> {
    usize::try_from(instance).ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn recording(path: &str) -> Recording {
        let bytes =
            std::fs::read(format!("{}/../../{path}", env!("CARGO_MANIFEST_DIR"))).expect("bundled file");
        let name = path.rsplit('/').next().expect("a name");
        let mut r = Recording::with_size(name, bytes.len());
        for piece in bytes.chunks(1000) {
            r.fill(piece).expect("fits");
        }
        r
    }

    #[test]
    fn filled_in_pieces_gives_the_libraries_document() {
        let mut r = recording("tests/data/real/hamagure_set1/data-set_1.csv");
        let view = r.analyse_options(Options::default()).expect("an answer");
        let input = Input::new(Source::bytes("data-set_1.csv", r.bytes.to_vec()), Default::default());
        let direct = magfit_analysis::fit(&input, &Options::default()).expect("an answer");
        assert_eq!(view.json, direct.json().expect("json"));
        assert_eq!(r.render_format("json", None).expect("json"), view.json);
        assert_eq!(view.magnetometers.len(), 1);
        assert_eq!(r.raw(0).len(), 3 * 3000);
        assert_eq!(r.calibrated(0).len(), 3 * 3000);
    }

    #[test]
    fn a_log_with_two_magnetometers_gives_each() {
        let mut r = recording("tests/data/real/px4_flight_review_ekf_failure/ekf_failure.ulg");
        let view = r.analyse_options(Options::default()).expect("an answer");
        assert_eq!(view.path, "several");
        assert_eq!(view.magnetometers.len(), 2);
        assert!(view.json.lines().count() == 2);
        assert!(r
            .render_format("c", Some(view.magnetometers[1].instance))
            .expect("a header")
            .contains("MAG_OFFSET"));
    }

    #[test]
    fn a_bad_file_gives_the_libraries_message() {
        let mut r = Recording::with_size("bad.csv", 12);
        r.fill(b"1,2,3\noops\n\n").expect("fits");
        let e = r.analyse_options(Options::default()).err().expect("an error");
        assert!(e.starts_with("bad.csv:"), "{e}");
    }

    #[test]
    fn motioncal_needs_units_and_converts_to_microtesla() {
        let mut r = recording("tests/data/real/hamagure_set1/data-set_1.csv");
        r.analyse_options(Options::default()).expect("an answer");
        assert!(r.motioncal_packet(None).is_err());
        let gauss = options_of(r#"{"units":"gauss"}"#).expect("options");
        r.analyse_options(gauss).expect("an answer");
        let packet = r.motioncal_packet(None).expect("a packet");
        assert_eq!(packet.len(), magfit_io::motioncal::PACKET);
        let field = f32::from_le_bytes(packet[38..42].try_into().expect("4 bytes"));
        assert!((field - 41.25).abs() < 0.1, "{field} µT");
    }

    #[test]
    fn options_take_the_command_lines_names() {
        let o = options_of(r#"{"model":"sphere","units":"uT","lat":52.0,"lon":13.0,"date":"2026-06-01","instance":1,"vehicle":true}"#)
            .expect("options");
        assert_eq!(o.model, magfit::Model::Sphere);
        assert_eq!(o.field_flags.site.lat, Some(52.0));
        assert_eq!(o.input.instance, Some(1));
        assert!(o.vehicle);
        assert!(options_of(r#"{"model":"cube"}"#).is_err());
    }
}
