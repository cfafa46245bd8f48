//! `magfit.read`, and `magfit.fit` / `magfit.judge` of what it read: the analysis of
//! `magfit-analysis`, the one the command line does, with the command line's options
//! under their names in snake_case. The answers are held as the command line's text and
//! JSON, so Python and the CLI cannot drift apart.

use crate::{to_plain, Calibration, InputError, Judgement, MagfitError};
use magfit_analysis::options::InputFlags;
use magfit_analysis::{Input, Notice, Options};
use magfit_io::Source;
use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyTuple};
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::{Arc, Mutex};

/// Run `work` with the interpreter released; a panic becomes a `MagfitError` (nothing
/// unwinds into Python), an analysis error an `InputError` with the CLI's message.
fn analyse<T: Send>(
    py: Python<'_>,
    work: impl FnOnce() -> Result<T, magfit_io::Error> + Send,
) -> PyResult<T> {
    match py.detach(|| catch_unwind(AssertUnwindSafe(work))) {
        Ok(Ok(value)) => Ok(value),
        Ok(Err(e)) => Err(InputError::new_err(e.to_string())),
        Err(panic) => {
            let why = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_default();
            Err(MagfitError::new_err(format!("internal error (please report it): {why}")))
        }
    }
}

/// The notices an analysis gives, each once, as the command line words them (without
/// its `magfit: ` prefix).
#[derive(Clone, Default)]
struct Notes(Arc<Mutex<Vec<String>>>);

impl Notes {
    fn input(&self, source: Source, flags: InputFlags) -> Input {
        let mut input = Input::new(source, flags);
        let notes = self.0.clone();
        input.notify = Arc::new(move |notice: &Notice| {
            let line = match notice {
                Notice::Note { source, text } => format!("note: {source}: {text}"),
                Notice::Warning(text) => format!("warning: {text}"),
            };
            let mut seen = notes.lock().unwrap_or_else(|e| e.into_inner());
            if !seen.contains(&line) {
                seen.push(line);
            }
        });
        input
    }

    fn take(&self) -> Vec<String> {
        std::mem::take(&mut *self.0.lock().unwrap_or_else(|e| e.into_inner()))
    }
}

/// One magnetometer of a recording: its instance, device id, columns and readings.
#[pyclass(module = "magfit", frozen)]
pub struct Magnetometer {
    m: magfit_analysis::recording::Magnetometer,
}

#[pymethods]
impl Magnetometer {
    /// Its number (the ``instance`` option), 0 when the file holds one.
    #[getter]
    fn instance(&self) -> usize {
        self.m.instance
    }
    /// For a person: its columns, or its rows.
    #[getter]
    fn label(&self) -> String {
        self.m.label.clone()
    }
    /// A flight log's device id, when it has one.
    #[getter]
    fn device_id(&self) -> Option<u64> {
        self.m.device_id
    }
    /// The columns its x, y, z were read from.
    #[getter]
    fn columns(&self) -> Vec<String> {
        self.m.columns.to_vec()
    }
    /// How they were chosen.
    #[getter]
    fn column_note(&self) -> String {
        self.m.column_note.clone()
    }
    /// The readings, in the file's units, shape (N, 3).
    #[getter]
    fn readings<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        rows(py, &self.m.readings)
    }
    fn __repr__(&self) -> String {
        let id = self.m.device_id.map_or("None".into(), |d| d.to_string());
        format!(
            "Magnetometer(instance={}, device_id={id}, columns={:?}, readings={})",
            self.m.instance,
            self.m.columns,
            self.m.readings.len()
        )
    }
}

/// An (N, K) array of rows.
fn rows<'py, const K: usize>(py: Python<'py>, rows: &[[f64; K]]) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let flat: Vec<f64> = rows.iter().flatten().copied().collect();
    PyArray1::from_vec(py, flat).reshape([rows.len(), K])
}

/// What a recording holds, as `magfit.read` found it: every magnetometer with its device
/// id and readings, and beside the first one's rows the time, accelerometer, gyroscope,
/// attitude, position and current (`NaN` where a row has none), the notes and the header.
///
/// ``magfit.fit(recording, **options)`` and ``magfit.judge(recording, **options)``
/// analyse it as the command line does. Pickles (as its bytes and name).
#[pyclass(module = "magfit", frozen)]
pub struct Recording {
    source: Source,
    flags: InputFlags,
    data: magfit_analysis::recording::Recording,
}

#[pymethods]
impl Recording {
    /// The file's name (the path, or the name given with bytes).
    #[getter]
    fn source(&self) -> String {
        self.source.name()
    }
    /// Every magnetometer, the first the one the analysis takes by default.
    #[getter]
    fn magnetometers(&self) -> Vec<Magnetometer> {
        self.data.magnetometers.iter().map(|m| Magnetometer { m: m.clone() }).collect()
    }
    /// The first magnetometer's readings, shape (N, 3).
    #[getter]
    fn readings<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        rows(py, self.data.magnetometers.first().map_or(&[][..], |m| &m.readings))
    }
    /// The time column's values in seconds (None without one that increases).
    #[getter]
    fn time<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.data.time.as_ref().map(|(_, t)| PyArray1::from_slice(py, t))
    }
    /// The time column's name.
    #[getter]
    fn time_column(&self) -> Option<String> {
        self.data.time.as_ref().map(|(n, _)| n.clone())
    }
    /// The accelerometer (columns named like one), shape (N, 3), or None.
    #[getter]
    fn accelerometer<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray2<f64>>>> {
        self.data.accelerometer.as_ref().map(|t| rows(py, &t.values)).transpose()
    }
    /// Its columns.
    #[getter]
    fn accelerometer_columns(&self) -> Option<Vec<String>> {
        self.data.accelerometer.as_ref().map(|t| t.columns.to_vec())
    }
    /// The gyroscope (columns named like one), in the file's units, shape (N, 3), or None.
    #[getter]
    fn gyroscope<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray2<f64>>>> {
        self.data.gyroscope.as_ref().map(|t| rows(py, &t.values)).transpose()
    }
    /// Its columns.
    #[getter]
    fn gyroscope_columns(&self) -> Option<Vec<String>> {
        self.data.gyroscope.as_ref().map(|t| t.columns.to_vec())
    }
    /// A flight log's attitude quaternion (w, x, y, z), shape (N, 4), or None.
    #[getter]
    fn attitude<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray2<f64>>>> {
        self.data.attitude.as_ref().map(|a| rows(py, a)).transpose()
    }
    /// Position (lat_deg, lon_deg, alt_m), shape (N, 3), or None.
    #[getter]
    fn position<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray2<f64>>>> {
        self.data.position.as_ref().map(|p| rows(py, p)).transpose()
    }
    /// The current, amperes, shape (N,), or None.
    #[getter]
    fn current<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.data.current.as_ref().map(|c| PyArray1::from_slice(py, c))
    }
    /// The units the file states, if it does.
    #[getter]
    fn units(&self) -> Option<String> {
        self.data.units.clone()
    }
    /// What reading noticed: a flight log's summary, the shape read, what was left out.
    #[getter]
    fn notes(&self) -> Vec<String> {
        self.data.notes.clone()
    }
    /// Every column the file's header names.
    #[getter]
    fn header(&self) -> Vec<String> {
        self.data.header.clone()
    }
    /// Everything above as plain Python (lists, not arrays; `NaN` as None).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_plain(py, &serde_json::to_value(&self.data).map_err(|e| MagfitError::new_err(e.to_string()))?)
    }
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let bytes = match &self.source {
            Source::Bytes { bytes, .. } => bytes.to_vec(),
            Source::File(path) => std::fs::read(path)
                .map_err(|e| InputError::new_err(format!("{path}: cannot be read to pickle it: {e}")))?,
            Source::Stdin => return Err(MagfitError::new_err("standard input cannot be pickled")),
        };
        let read = py.import("magfit")?.getattr("read")?;
        let args = (
            PyBytes::new(py, &bytes),
            self.source.name(),
            self.flags.columns.clone(),
            self.flags.skip_bad_lines,
        )
            .into_pyobject(py)?;
        Ok((read, args))
    }
    fn __repr__(&self) -> String {
        let ms: Vec<String> = self
            .data
            .magnetometers
            .iter()
            .map(|m| match m.device_id {
                Some(id) => format!("{} (device {id}): {} readings", m.instance, m.readings.len()),
                None => format!("{}: {} readings", m.instance, m.readings.len()),
            })
            .collect();
        format!("Recording({:?}, magnetometers=[{}])", self.source.name(), ms.join("; "))
    }
}

/// Read a recording: a path (str or os.PathLike) or bytes with the ``name`` they came
/// under (a flight log is told by its first bytes; a text table's name says nothing).
///
/// ``columns`` ("mx,my,mz" or a list) and ``skip_bad_lines`` are ``magfit``'s ``--columns``
/// and ``--skip-bad-lines``. Raises :class:`InputError` with the message the command line
/// prints for the file.
///
/// >>> import magfit
/// >>> r = magfit.read("tests/data/real/hamagure_set1/data-set_1.csv")  # doctest: +SKIP
/// >>> r.readings.shape  # doctest: +SKIP
/// (5000, 3)
#[pyfunction]
#[pyo3(signature = (path_or_bytes, name=None, columns=None, skip_bad_lines=false))]
pub fn read(
    py: Python<'_>,
    path_or_bytes: &Bound<'_, PyAny>,
    name: Option<String>,
    columns: Option<&Bound<'_, PyAny>>,
    skip_bad_lines: bool,
) -> PyResult<Recording> {
    let builtins = py.import("builtins")?;
    let is = |t: &str| -> PyResult<bool> { path_or_bytes.is_instance(&builtins.getattr(t)?) };
    let source = if is("bytes")? || is("bytearray")? || is("memoryview")? {
        let bytes = builtins.getattr("bytes")?.call1((path_or_bytes,))?;
        let bytes = bytes.downcast::<PyBytes>()?.as_bytes().to_vec();
        Source::bytes(name.as_deref().unwrap_or("<bytes>"), bytes)
    } else {
        let path: String = py
            .import("os")?
            .call_method1("fspath", (path_or_bytes,))
            .and_then(|p| p.extract())
            .map_err(|_| PyTypeError::new_err("read() takes a path (str or os.PathLike) or bytes"))?;
        if name.is_some() {
            return Err(PyTypeError::new_err("read(): name= names bytes; a path is its own name"));
        }
        Source::from_arg(&path)
    };
    let columns = match columns {
        Some(c) => {
            Some(column_list(c).ok_or_else(|| PyTypeError::new_err("columns: a str or a list of names"))?)
        }
        None => None,
    };
    let flags = InputFlags { columns, skip_bad_lines, instance: None };
    let input = Input::new(source.clone(), flags.clone());
    let data = analyse(py, || magfit_analysis::recording::read(&input))?;
    Ok(Recording { source, flags, data })
}

/// A list of columns as the command line's "A,B,C".
fn column_list(v: &Bound<'_, PyAny>) -> Option<String> {
    if let Ok(s) = v.extract::<String>() {
        return Some(s);
    }
    let items: Vec<Bound<'_, PyAny>> = v.try_iter().ok()?.collect::<PyResult<_>>().ok()?;
    let parts: Option<Vec<String>> = items
        .iter()
        .map(|i| i.extract::<String>().ok().or_else(|| i.extract::<i64>().ok().map(|n| n.to_string())))
        .collect();
    Some(parts?.join(","))
}

pub fn no_positional(args: &Bound<'_, PyTuple>, what: &str) -> PyResult<()> {
    match args.len() {
        0 => Ok(()),
        _ => Err(PyTypeError::new_err(format!(
            "{what}() of a Recording takes its options by name (as magfit {what}'s flags: units=\"uT\", …)"
        ))),
    }
}

/// Options `magfit judge` has no flag for.
const NOT_JUDGE: [&str; 8] =
    ["model", "no_refine", "orientation", "position", "lag", "rows_where", "attitude", "attitude_model"];
/// Options given as "A,B,C", which may also be lists.
const LISTS: [&str; 5] = ["columns", "acc_columns", "gyro", "orientation", "position"];
/// Each option that needs another, as the command line's flags do.
const REQUIRES: [(&str, &str); 8] = [
    ("lat", "lon"),
    ("lon", "lat"),
    ("alt", "lat"),
    ("date", "lat"),
    ("position", "orientation"),
    ("lag", "orientation"),
    ("rows_where", "orientation"),
    ("gyro_units", "gyro"),
];

/// The names of every option, in the order of the library's `Options`.
pub fn option_names() -> Vec<String> {
    match serde_json::to_value(Options::default()) {
        Ok(Value::Object(map)) => map.keys().cloned().collect(),
        _ => Vec::new(),
    }
}

/// A keyword argument as JSON.
fn json_of(key: &str, v: &Bound<'_, PyAny>) -> PyResult<Value> {
    let bad = || {
        PyTypeError::new_err(format!(
            "{key}: a number, str or bool, got {}",
            v.get_type().name().map(|n| n.to_string()).unwrap_or_default()
        ))
    };
    if v.is_none() {
        return Ok(Value::Null);
    }
    if let Ok(b) = v.downcast::<pyo3::types::PyBool>() {
        return Ok(Value::Bool(b.is_true()));
    }
    if let Ok(s) = v.extract::<String>() {
        return Ok(Value::String(s));
    }
    if let Ok(i) = v.extract::<i64>() {
        return Ok(Value::from(i));
    }
    if let Ok(f) = v.extract::<f64>() {
        return serde_json::Number::from_f64(f)
            .map(Value::Number)
            .ok_or_else(|| MagfitError::new_err(format!("{key}: must be a finite number, got {f}")));
    }
    if key == "acc_calibration" {
        if let Ok(p) = v.py().import("os")?.call_method1("fspath", (v,)) {
            return Ok(Value::String(p.extract()?));
        }
    }
    if LISTS.contains(&key) {
        return column_list(v).map(Value::String).ok_or_else(bad);
    }
    Err(bad())
}

/// The options of `command` ("fit" or "judge") from keyword arguments named as its
/// flags, over the recording's own reading flags.
fn options(command: &str, flags: &InputFlags, kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<Options> {
    let names = option_names();
    let mut given = Map::new();
    if let Some(kwargs) = kwargs {
        for (k, v) in kwargs.iter() {
            let key: String = k.extract()?;
            let unknown = !names.contains(&key)
                || (command == "fit" && key == "window")
                || (command == "judge" && NOT_JUDGE.contains(&key.as_str()));
            if unknown {
                let flag = key.replace('_', "-");
                return Err(PyTypeError::new_err(format!(
                    "{command}() got an unknown option {key:?}: magfit {command} has no --{flag} (its options: {})",
                    names
                        .iter()
                        .filter(|n| !(command == "fit" && n.as_str() == "window"))
                        .filter(|n| !(command == "judge" && NOT_JUDGE.contains(&n.as_str())))
                        .cloned()
                        .collect::<Vec<_>>()
                        .join(", ")
                )));
            }
            let value = json_of(&key, &v)?;
            if !value.is_null() {
                given.insert(key, value);
            }
        }
    }
    for (option, needs) in REQUIRES {
        if given.contains_key(option) && !given.contains_key(needs) {
            return Err(MagfitError::new_err(format!("{option} needs {needs}")));
        }
    }
    let check = |key: &str, valid: fn(&str) -> Result<_, String>| -> PyResult<()> {
        match given.get(key) {
            Some(v) => {
                valid(&v.to_string()).map(|_| ()).map_err(|e| MagfitError::new_err(format!("{key}: {e}")))
            }
            None => Ok(()),
        }
    };
    check("field", |s| magfit_analysis::options::positive_field(s).map(|_| ()))?;
    check("max_error", |s| magfit_analysis::options::vector_error_limit(s).map(|_| ()))?;
    check("window", |s| magfit_analysis::options::window_size(s).map(|_| ()))?;
    if let Some(u) = given.get("gyro_units") {
        if !matches!(u.as_str(), Some("rad/s" | "deg/s")) {
            return Err(MagfitError::new_err(format!("gyro_units: rad/s or deg/s, got {u}")));
        }
    }
    // Each alone first, so that a bad value is named.
    for (k, v) in &given {
        let one = Value::Object(Map::from_iter([(k.clone(), v.clone())]));
        if let Err(e) = serde_json::from_value::<Options>(one) {
            return Err(MagfitError::new_err(format!("{k}: {e}")));
        }
    }
    let mut all = match serde_json::to_value(flags) {
        Ok(Value::Object(map)) => map,
        _ => Map::new(),
    };
    all.extend(given);
    serde_json::from_value(Value::Object(all)).map_err(|e| MagfitError::new_err(e.to_string()))
}

/// What an analysis answered, kept as the command line prints it.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct State {
    /// "fit" or "judge".
    command: String,
    /// The path taken: sphere, vehicle, attitude, oriented or several.
    path: String,
    source: String,
    text: String,
    json: String,
    /// Each magnetometer's, for a file with several.
    #[serde(default)]
    magnetometers: Vec<State>,
    #[serde(default)]
    notes: Vec<String>,
}

fn fit_state(answer: &magfit_analysis::Answer, source: &str) -> Result<State, magfit_io::Error> {
    let magnetometers = match answer {
        magfit_analysis::Answer::Several { each, .. } => each
            .iter()
            .map(|(_, a)| a.as_ref().map_err(Clone::clone).and_then(|a| fit_state(a, source)))
            .collect::<Result<_, _>>()?,
        _ => Vec::new(),
    };
    Ok(State {
        command: "fit".into(),
        path: answer.path().into(),
        source: source.into(),
        text: answer.text()?,
        json: answer.json()?,
        magnetometers,
        notes: Vec::new(),
    })
}

fn judge_state(judged: &magfit_analysis::Judged, source: &str) -> Result<State, magfit_io::Error> {
    use magfit_analysis::Judged;
    let (path, magnetometers) = match judged {
        Judged::Sphere { .. } => ("sphere", Vec::new()),
        Judged::Vehicle(_) => ("vehicle", Vec::new()),
        Judged::Attitude(_) => ("attitude", Vec::new()),
        Judged::Several { each, .. } => (
            "several",
            each.iter()
                .map(|(_, j)| j.as_ref().map_err(Clone::clone).and_then(|j| judge_state(j, source)))
                .collect::<Result<_, _>>()?,
        ),
    };
    Ok(State {
        command: "judge".into(),
        path: path.into(),
        source: source.into(),
        text: judged.text()?,
        json: judged.json()?,
        magnetometers,
        notes: Vec::new(),
    })
}

pub fn fit(py: Python<'_>, recording: &Recording, kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<Report> {
    let options = options("fit", &recording.flags, kwargs)?;
    let notes = Notes::default();
    let input = notes.input(recording.source.clone(), options.input.clone());
    let source = recording.source.name();
    let mut state =
        analyse(py, || magfit_analysis::fit(&input, &options).and_then(|a| fit_state(&a, &source)))?;
    state.notes = notes.take();
    Report::new(state)
}

pub fn judge(py: Python<'_>, recording: &Recording, kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<Report> {
    let options = options("judge", &recording.flags, kwargs)?;
    let notes = Notes::default();
    let input = notes.input(recording.source.clone(), options.input.clone());
    let source = recording.source.name();
    let mut state =
        analyse(py, || magfit_analysis::judge(&input, &options).and_then(|j| judge_state(&j, &source)))?;
    state.notes = notes.take();
    Report::new(state)
}

/// What ``magfit.fit`` or ``magfit.judge`` of a :class:`Recording` answered: the path
/// taken, the verdict, the calibration(s), the command line's text (``text()``) and JSON
/// (``to_json()``: ``magfit fit --format json``'s document, or JSON lines, one per
/// magnetometer, for a file with several, as ``--format json-lines``). Pickles.
#[pyclass(module = "magfit", frozen)]
pub struct Report {
    state: State,
    /// The document, or for several magnetometers each one's.
    doc: Value,
}

impl Report {
    fn new(state: State) -> PyResult<Self> {
        let doc = match state.path.as_str() {
            "several" => Value::Null,
            _ => serde_json::from_str(&state.json).map_err(|e| MagfitError::new_err(e.to_string()))?,
        };
        Ok(Report { state, doc })
    }

    fn get(&self, key: &str) -> Option<&Value> {
        self.doc.get(key).or_else(|| self.doc.get("overall").and_then(|o| o.get(key)))
    }

    fn parts(&self) -> PyResult<Vec<Report>> {
        self.state.magnetometers.iter().cloned().map(Report::new).collect()
    }
}

#[pymethods]
impl Report {
    /// "fit" or "judge".
    #[getter]
    fn command(&self) -> String {
        self.state.command.clone()
    }
    /// The path taken: "sphere", "vehicle", "attitude", "oriented", or "several" (then
    /// ``magnetometers`` holds each one's report).
    #[getter]
    fn path(&self) -> String {
        self.state.path.clone()
    }
    /// The recording's name.
    #[getter]
    fn source(&self) -> String {
        self.state.source.clone()
    }
    /// "accept" or "reject" (for several magnetometers: accept when each is accepted);
    /// None when the path gives none (the orientation-aided fit).
    #[getter]
    fn verdict(&self) -> PyResult<Option<String>> {
        if self.state.path == "several" {
            let each = self.parts()?.iter().map(|p| p.verdict()).collect::<PyResult<Vec<_>>>()?;
            let all = each.iter().all(|v| v.as_deref() == Some("accept"));
            return Ok(Some(if all { "accept" } else { "reject" }.into()));
        }
        Ok(self.get("verdict").and_then(Value::as_str).map(String::from))
    }
    /// The magnetometer's instance, when the file has several (or one was asked for).
    #[getter]
    fn instance(&self) -> Option<u64> {
        self.get("instance").and_then(Value::as_u64)
    }
    /// A flight log's device id of the magnetometer, when it has one.
    #[getter]
    fn device_id(&self) -> Option<u64> {
        self.get("device_id").and_then(Value::as_u64)
    }
    /// The full-sphere vector error ε predicted (the sphere path; None on others).
    #[getter]
    fn predicted_error(&self) -> Option<f64> {
        self.get("predicted_error").and_then(Value::as_f64)
    }
    /// The heading error predicted, degrees (the vehicle and attitude paths).
    #[getter]
    fn predicted_heading_error_deg(&self) -> Option<f64> {
        self.get("predicted_heading_error_deg").and_then(Value::as_f64)
    }
    /// The calibration (`fit`; None for several magnetometers, see ``calibrations``, and
    /// for `judge`).
    #[getter]
    fn calibration(&self) -> Option<Calibration> {
        match (self.state.command.as_str(), self.state.path.as_str()) {
            ("fit", p) if p != "several" => Calibration::of_document(&self.doc),
            _ => None,
        }
    }
    /// Every magnetometer's calibration (`fit`), in the order of their instances.
    #[getter]
    fn calibrations(&self) -> PyResult<Vec<Calibration>> {
        match self.state.path.as_str() {
            "several" => Ok(self.parts()?.iter().filter_map(Report::calibration).collect()),
            _ => Ok(self.calibration().into_iter().collect()),
        }
    }
    /// The judgement of readings that turned over (`judge` on the sphere path), else None.
    #[getter]
    fn judgement(&self) -> PyResult<Option<Judgement>> {
        match (self.state.command.as_str(), self.state.path.as_str()) {
            ("judge", "sphere") => Judgement::from_json(&self.state.json).map(Some),
            _ => Ok(None),
        }
    }
    /// Each magnetometer's report, for a file with several; else empty.
    #[getter]
    fn magnetometers(&self) -> PyResult<Vec<Report>> {
        self.parts()
    }
    /// The notes and warnings reading gave ("note: FILE: …", "warning: …"), each once.
    #[getter]
    fn notes(&self) -> Vec<String> {
        self.state.notes.clone()
    }
    /// The text ``magfit fit`` (or ``judge``) prints.
    fn text(&self) -> String {
        self.state.text.clone()
    }
    /// ``magfit fit --format json``'s document (``judge``'s for a judgement); JSON lines,
    /// one per magnetometer, for several.
    fn to_json(&self) -> String {
        self.state.json.clone()
    }
    /// The document as a dict; for several magnetometers ``{"source": …,
    /// "magnetometers": [each one's document]}``.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        match self.state.path.as_str() {
            "several" => {
                let d = PyDict::new(py);
                d.set_item("source", &self.state.source)?;
                let each = self.parts()?.iter().map(|p| p.to_dict(py)).collect::<PyResult<Vec<_>>>()?;
                d.set_item("magnetometers", each)?;
                Ok(d.into_any())
            }
            _ => to_plain(py, &self.doc),
        }
    }
    /// A report from what ``__reduce__`` keeps (its state as JSON).
    #[staticmethod]
    fn _from_state(state: &str) -> PyResult<Self> {
        let state: State =
            serde_json::from_str(state).map_err(|e| MagfitError::new_err(format!("not a report: {e}")))?;
        Report::new(state)
    }
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let from = py.get_type::<Report>().getattr("_from_state")?;
        let state = serde_json::to_string(&self.state).map_err(|e| MagfitError::new_err(e.to_string()))?;
        Ok((from, PyTuple::new(py, [state])?))
    }
    fn __eq__(&self, other: &Self) -> bool {
        self.state.command == other.state.command
            && self.state.path == other.state.path
            && self.state.text == other.state.text
            && self.state.json == other.state.json
    }
    fn __repr__(&self) -> PyResult<String> {
        Ok(format!(
            "Report({} of {:?}: path={}, verdict={})",
            self.state.command,
            self.state.source,
            self.state.path,
            self.verdict()?.unwrap_or_else(|| "None".into())
        ))
    }
}
