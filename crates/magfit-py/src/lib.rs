//! magfit for Python: numpy in, numpy out, the numbers of the `magfit` command line.
//!
//! A thin layer over the core's pipeline (`magfit::calibrate`): samples become a slice of
//! the core's vectors (without a copy when they are a C-contiguous float64 array), the
//! work runs with the interpreter released, and the results are the documents of
//! `magfit-io` that the command line prints, held as typed values, so that Python and the
//! CLI cannot drift apart. Arrays of numbers come back as numpy arrays.

use magfit::judge::JudgeOptions;
use magfit::nalgebra::{Matrix3, Vector3};
use magfit::Model;
use magfit_io::output::{FitReport, JudgementJson};
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::create_exception;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};
use serde::{Deserialize, Serialize};
use serde_json::Value;

mod analysis;

create_exception!(
    magfit,
    MagfitError,
    PyValueError,
    "Any error magfit reports: bad input or data no calibration fits."
);
create_exception!(magfit, InputError, MagfitError, "The samples are not an (N, 3) array of finite numbers.");
create_exception!(magfit, TooFewSamplesError, MagfitError, "Fewer samples than the model needs.");
create_exception!(
    magfit,
    DegenerateError,
    MagfitError,
    "The samples do not describe an ellipsoid: identical, on one plane, or too elongated."
);
create_exception!(magfit, CalibrationError, MagfitError, "A calibration document that cannot be read.");

/// The exception for a core error, with the command line's message.
fn error(e: magfit::Error) -> PyErr {
    let message = e.to_string();
    match e {
        magfit::Error::NonFinite { .. } => InputError::new_err(message),
        magfit::Error::TooFewSamples { .. } => TooFewSamplesError::new_err(message),
        magfit::Error::InvalidCalibration(_) => CalibrationError::new_err(message),
        _ => DegenerateError::new_err(message),
    }
}

/// Samples as the core's vectors: borrowed from a C-contiguous float64 (N, 3) array,
/// else converted by `numpy.asarray`.
struct Samples<'py> {
    array: PyReadonlyArray2<'py, f64>,
}

impl<'py> Samples<'py> {
    fn new(samples: &Bound<'py, PyAny>) -> PyResult<Self> {
        let array = match samples.extract::<PyReadonlyArray2<'py, f64>>() {
            Ok(a) => a,
            Err(_) => {
                let numpy = samples.py().import("numpy")?;
                let converted = numpy
                    .call_method1("ascontiguousarray", (samples, numpy.getattr("float64")?))
                    .map_err(|e| InputError::new_err(format!("samples are not numbers: {e}")))?;
                converted.extract::<PyReadonlyArray2<'py, f64>>().map_err(|_| {
                    let shape = converted.getattr("shape").map(|s| s.to_string()).unwrap_or_default();
                    InputError::new_err(format!("samples must be an (N, 3) array, got shape {shape}"))
                })?
            }
        };
        let shape = array.shape();
        if shape[1] != 3 {
            return Err(InputError::new_err(format!(
                "samples must be an (N, 3) array, got shape ({}, {})",
                shape[0], shape[1]
            )));
        }
        Ok(Samples { array })
    }

    /// The vectors, borrowed when the array is contiguous.
    fn vectors(&self) -> std::borrow::Cow<'_, [Vector3<f64>]> {
        // `as_slice` also takes a Fortran-ordered array, whose rows are not consecutive.
        match self.array.as_slice().ok().filter(|_| self.array.is_c_contiguous()) {
            Some(flat) => std::borrow::Cow::Borrowed(bytemuck::cast_slice(flat)),
            None => {
                let a = self.array.as_array();
                std::borrow::Cow::Owned(
                    a.rows().into_iter().map(|r| Vector3::new(r[0], r[1], r[2])).collect(),
                )
            }
        }
    }
}

fn model(name: &str) -> PyResult<Model> {
    name.parse().map_err(|_| {
        MagfitError::new_err(format!("model must be sphere, axis, ellipsoid or auto, got {name:?}"))
    })
}

fn judge_options(field: Option<f64>, max_error: f64) -> PyResult<JudgeOptions> {
    if let Some(f) = field {
        if !(f.is_finite() && f > 0.0) {
            return Err(MagfitError::new_err(format!("field must be a positive number, got {f}")));
        }
    }
    if !(max_error.is_finite() && max_error > 0.0 && max_error < 1.0) {
        return Err(MagfitError::new_err(format!("max_error is a fraction (0.01 = 1 %), got {max_error}")));
    }
    Ok(JudgeOptions { field, max_error, paper_constants: false })
}

/// A JSON value as Python: arrays of numbers (nested or not) as numpy arrays.
fn to_python<'py>(py: Python<'py>, v: &Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        Value::Null => py.None().into_bound(py),
        Value::Bool(b) => b.into_pyobject(py)?.to_owned().into_any(),
        Value::Number(n) => match n.as_i64() {
            Some(i) => i.into_pyobject(py)?.into_any(),
            None => n.as_f64().unwrap_or(f64::NAN).into_pyobject(py)?.into_any(),
        },
        Value::String(s) => s.into_pyobject(py)?.into_any(),
        Value::Array(items) => match numeric(items) {
            Some(array) => array_to_numpy(py, items, array)?,
            None => PyList::new(py, items.iter().map(|i| to_python(py, i)).collect::<PyResult<Vec<_>>>()?)?
                .into_any(),
        },
        Value::Object(map) => {
            let d = PyDict::new(py);
            for (k, v) in map {
                d.set_item(k, to_python(py, v)?)?;
            }
            d.into_any()
        }
    })
}

/// The shape of an array of numbers, or of equally long arrays of numbers.
fn numeric(items: &[Value]) -> Option<(usize, Option<usize>)> {
    if items.iter().all(Value::is_number) {
        return Some((items.len(), None));
    }
    let width = items.first()?.as_array()?.len();
    items
        .iter()
        .all(|i| i.as_array().is_some_and(|r| r.len() == width && r.iter().all(Value::is_number)))
        .then_some((items.len(), Some(width)))
}

fn array_to_numpy<'py>(
    py: Python<'py>,
    items: &[Value],
    (rows, width): (usize, Option<usize>),
) -> PyResult<Bound<'py, PyAny>> {
    let flat: Vec<&Value> = match width {
        None => items.iter().collect(),
        Some(_) => items.iter().flat_map(|r| r.as_array().into_iter().flatten()).collect(),
    };
    let integers = flat.iter().all(|v| v.is_i64());
    let shape = width.map_or(vec![rows], |w| vec![rows, w]);
    if integers {
        let data: Vec<i64> = flat.iter().filter_map(|v| v.as_i64()).collect();
        Ok(PyArray1::from_vec(py, data).reshape(shape)?.into_any())
    } else {
        let data: Vec<f64> = flat.iter().map(|v| v.as_f64().unwrap_or(f64::NAN)).collect();
        Ok(PyArray1::from_vec(py, data).reshape(shape)?.into_any())
    }
}

/// A JSON value as a Python dict (plain lists, as `json.loads` gives).
fn to_plain<'py>(py: Python<'py>, v: &Value) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.call_method1("loads", (v.to_string(),))
}

/// What a calibration document says of its fit (every part optional: a document may
/// hold only `offset`, `matrix` and `field`).
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
struct Summary {
    residual_rms: Option<f64>,
    model: Option<String>,
    refined: Option<bool>,
    #[serde(default)]
    warnings: Vec<String>,
    samples: Option<u64>,
    verdict: Option<String>,
    predicted_error: Option<f64>,
}

/// The document behind a calibration: the one `magfit fit -o` writes, of a fit made
/// here, or a document read back as it was.
#[derive(Debug)]
enum Document {
    Fitted(Box<FitReport>),
    Read(Value),
}

/// A calibration: `calibrated = matrix · (raw − offset)`, and what was found fitting it.
///
/// Made by `magfit.fit`, or read with `Calibration.from_json` from what `magfit fit -o`
/// writes. Pickles (through its JSON) and compares equal to its own round trip.
#[pyclass(module = "magfit", frozen)]
struct Calibration {
    calibration: magfit::Calibration,
    summary: Summary,
    document: Document,
}

impl Calibration {
    fn fitted(report: FitReport) -> Self {
        let r = &report;
        let summary = Summary {
            residual_rms: Some(r.residual_rms),
            model: Some(r.model.to_string()),
            refined: Some(r.refined),
            warnings: r.warnings.clone(),
            samples: Some(r.samples as u64),
            verdict: Some(r.verdict.name().to_string()),
            predicted_error: r.predicted_error,
        };
        let calibration = magfit::Calibration {
            offset: Vector3::from(r.offset),
            matrix: Matrix3::from_fn(|i, k| r.matrix[i][k]),
            field: r.field,
        };
        Calibration { calibration, summary, document: Document::Fitted(Box::new(report)) }
    }

    /// The calibration of a report's document (any path's: each has `offset`, `matrix`
    /// and `field`), what it says of its fit taken where it says it.
    pub(crate) fn of_document(doc: &Value) -> Option<Self> {
        let calibration: magfit::Calibration = serde_json::from_value(doc.clone()).ok()?;
        let number = |k: &str| doc.get(k).and_then(Value::as_f64);
        let text = |k: &str| doc.get(k).and_then(Value::as_str).map(String::from);
        let summary = Summary {
            residual_rms: number("residual_rms"),
            model: text("model"),
            refined: doc.get("refined").and_then(Value::as_bool),
            warnings: doc
                .get("warnings")
                .and_then(Value::as_array)
                .map(|w| w.iter().filter_map(|v| v.as_str().map(String::from)).collect())
                .unwrap_or_default(),
            samples: doc.get("samples").and_then(Value::as_u64),
            verdict: text("verdict"),
            predicted_error: number("predicted_error"),
        };
        Some(Calibration { calibration, summary, document: Document::Read(doc.clone()) })
    }

    /// The document as JSON values (for equality and dicts).
    fn value(&self) -> Value {
        match &self.document {
            Document::Fitted(r) => serde_json::to_value(r).expect("plain data serialises"),
            Document::Read(v) => v.clone(),
        }
    }
}

#[pymethods]
impl Calibration {
    /// Hard-iron offset, input units, shape (3,).
    #[getter]
    fn offset<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.calibration.offset.as_slice())
    }

    /// The symmetric positive definite matrix, shape (3, 3), rows first.
    #[getter]
    fn matrix<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let m = &self.calibration.matrix;
        let rows: Vec<Vec<f64>> = (0..3).map(|r| (0..3).map(|c| m[(r, c)]).collect()).collect();
        Ok(PyArray2::from_vec2(py, &rows)?)
    }

    /// The calibrated field magnitude, input units.
    #[getter]
    fn field(&self) -> f64 {
        self.calibration.field
    }

    /// RMS of |calibrated| / field − 1 over the samples fitted (None when read from a
    /// document without it).
    #[getter]
    fn residual_rms(&self) -> Option<f64> {
        self.summary.residual_rms
    }

    /// The model fitted: sphere, axis or ellipsoid.
    #[getter]
    fn model(&self) -> Option<String> {
        self.summary.model.clone()
    }

    /// Whether the geometric refinement's result was kept.
    #[getter]
    fn refined(&self) -> Option<bool> {
        self.summary.refined
    }

    /// What the user should know about this fit.
    #[getter]
    fn warnings(&self) -> Vec<String> {
        self.summary.warnings.clone()
    }

    /// Samples fitted.
    #[getter]
    fn samples(&self) -> Option<u64> {
        self.summary.samples
    }

    /// "accept" or "reject": the judgement of the samples fitted.
    #[getter]
    fn verdict(&self) -> Option<String> {
        self.summary.verdict.clone()
    }

    /// The full-sphere vector error ε predicted for this calibration.
    #[getter]
    fn predicted_error(&self) -> Option<f64> {
        self.summary.predicted_error
    }

    /// What the gyroscope showed, a dict (`gyro=`; None without it, or when it could not
    /// be used: then ``reasons`` says why).
    #[getter]
    fn gyro<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        match &self.document {
            Document::Fitted(r) => part(py, &r.gyro),
            Document::Read(v) => to_python(py, v.get("gyro").unwrap_or(&Value::Null)),
        }
    }

    /// Calibrate samples: an (N, 3) array in, an (N, 3) array out.
    fn apply<'py>(
        &self,
        py: Python<'py>,
        samples: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let s = Samples::new(samples)?;
        let v = s.vectors();
        let c = self.calibration;
        let out: Vec<f64> = py.detach(|| v.iter().flat_map(|h| c.apply(h).data.0[0]).collect());
        PyArray1::from_vec(py, out).reshape([v.len(), 3])
    }

    /// The document `magfit fit -o` writes, which `magfit apply` and `from_json` read.
    fn to_json(&self) -> String {
        match &self.document {
            Document::Fitted(r) => r.json(),
            Document::Read(v) => serde_json::to_string_pretty(v).expect("plain data serialises") + "\n",
        }
    }

    /// Everything `to_json` holds, as a dict.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_plain(py, &self.value())
    }

    /// Read a calibration document (`magfit fit -o`, or `to_json`).
    #[staticmethod]
    fn from_json(text: &str) -> PyResult<Self> {
        let calibration: magfit::Calibration = serde_json::from_str(text)
            .map_err(|e| CalibrationError::new_err(format!("not a calibration: {e}")))?;
        let doc: Value = serde_json::from_str(text).map_err(|e| CalibrationError::new_err(e.to_string()))?;
        let summary: Summary = serde_json::from_value(doc.clone())
            .map_err(|e| CalibrationError::new_err(format!("not a calibration document: {e}")))?;
        Ok(Calibration { calibration, summary, document: Document::Read(doc) })
    }

    fn __eq__(&self, other: &Self) -> bool {
        self.calibration == other.calibration && self.value() == other.value()
    }

    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let from_json = py.get_type::<Calibration>().getattr("from_json")?;
        Ok((from_json, PyTuple::new(py, [self.to_json()])?))
    }

    fn __repr__(&self) -> String {
        let c = &self.calibration;
        format!(
            "Calibration(offset=[{}, {}, {}], field={}, verdict={})",
            c.offset.x,
            c.offset.y,
            c.offset.z,
            c.field,
            self.summary.verdict.as_deref().unwrap_or("unknown")
        )
    }
}

/// A serialisable part of a document as Python (numpy arrays for arrays of numbers).
fn part<'py, T: Serialize>(py: Python<'py>, value: &T) -> PyResult<Bound<'py, PyAny>> {
    to_python(py, &serde_json::to_value(value).expect("plain data serialises"))
}

/// The judgement of samples: every field of `magfit judge --format json` as an attribute
/// (numpy arrays where the JSON has arrays of numbers), `windows` the judgements of the
/// windows, `to_dict()` the document.
#[pyclass(module = "magfit", frozen, eq)]
#[derive(PartialEq)]
struct Judgement {
    overall: JudgementJson,
    windows: Vec<JudgementJson>,
}

/// `magfit judge --format json`'s document.
#[derive(Serialize, Deserialize)]
struct JudgeDocument {
    overall: JudgementJson,
    #[serde(default)]
    windows: Vec<JudgementJson>,
}

#[pymethods]
impl Judgement {
    /// First sample judged, 0-based.
    #[getter]
    fn start(&self) -> usize {
        self.overall.start
    }
    /// One past the last sample judged.
    #[getter]
    fn end(&self) -> usize {
        self.overall.end
    }
    /// Samples judged.
    #[getter]
    fn samples(&self) -> usize {
        self.overall.samples
    }
    /// The paper's X: empty bins of the azimuth–elevation grid.
    #[getter]
    fn x_empty_bins(&self) -> usize {
        self.overall.indices.x_empty_bins
    }
    /// X normalised.
    #[getter]
    fn x_norm(&self) -> f64 {
        self.overall.indices.x_norm
    }
    /// The paper's Y: the span of the samples.
    #[getter]
    fn y_span(&self) -> f64 {
        self.overall.indices.y_span
    }
    /// Y normalised.
    #[getter]
    fn y_norm(&self) -> f64 {
        self.overall.indices.y_norm
    }
    /// The paper's Z: the volume of the samples' convex hull.
    #[getter]
    fn z_hull_volume(&self) -> f64 {
        self.overall.indices.z_hull_volume
    }
    /// Z normalised.
    #[getter]
    fn z_norm(&self) -> f64 {
        self.overall.indices.z_norm
    }
    /// The paper's fuzzy system's prediction of ε.
    #[getter]
    fn fuzzy_error(&self) -> f64 {
        self.overall.fuzzy_error
    }
    /// ε predicted from the fit's information (None: undetermined).
    #[getter]
    fn predicted_error(&self) -> Option<f64> {
        self.overall.predicted_error
    }
    /// The prediction's three parts, a dict (None with `predicted_error`).
    #[getter]
    fn prediction<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        part(py, &self.overall.prediction)
    }
    /// What a clipped axis leaves to extrapolation, a dict of `axis`, `beyond`, `moved`,
    /// `error` (None unless an axis saturates); its `error` is in `predicted_error`.
    #[getter]
    fn clip_extrapolation<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        part(py, &self.overall.clip_extrapolation)
    }
    /// Share of the sphere's equal-area cells holding a calibrated direction.
    #[getter]
    fn coverage(&self) -> f64 {
        self.overall.coverage
    }
    /// The largest empty regions: dicts of `direction` (an array), `fraction`, `advice`.
    #[getter]
    fn missing_directions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        part(py, &self.overall.missing_directions)
    }
    /// "accept" or "reject".
    #[getter]
    fn verdict(&self) -> &'static str {
        self.overall.verdict.name()
    }
    /// Why, for a person.
    #[getter]
    fn reasons(&self) -> Vec<String> {
        self.overall.reasons.clone()
    }
    /// What a robust fit left out, a dict (None for a window, or with `robust=False`).
    #[getter]
    fn outliers<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        part(py, &self.overall.outliers)
    }

    /// What the gyroscope showed, a dict (`gyro=`; None without it).
    #[getter]
    fn gyro<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        part(py, &self.overall.gyro)
    }

    /// The judgements of the windows (`window=N`), each with the fields of this one.
    #[getter]
    fn windows(&self) -> Vec<Judgement> {
        self.windows.iter().map(|w| Judgement { overall: w.clone(), windows: Vec::new() }).collect()
    }

    /// The document, as `magfit judge --format json` prints it: `{"overall": …, "windows": […]}`.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_plain(py, &serde_json::to_value(self.document()).expect("plain data serialises"))
    }

    fn to_json(&self) -> String {
        serde_json::to_string_pretty(&self.document()).expect("plain data serialises") + "\n"
    }

    #[staticmethod]
    fn from_json(text: &str) -> PyResult<Self> {
        let d: JudgeDocument =
            serde_json::from_str(text).map_err(|e| MagfitError::new_err(format!("not a judgement: {e}")))?;
        Ok(Judgement { overall: d.overall, windows: d.windows })
    }

    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let from_json = py.get_type::<Judgement>().getattr("from_json")?;
        Ok((from_json, PyTuple::new(py, [self.to_json()])?))
    }

    fn __repr__(&self) -> String {
        let o = &self.overall;
        let predicted = o.predicted_error.map_or("None".to_string(), |p| p.to_string());
        format!(
            "Judgement(verdict={}, predicted_error={predicted}, coverage={}, samples={})",
            o.verdict.name(),
            o.coverage,
            o.samples
        )
    }
}

impl Judgement {
    fn document(&self) -> JudgeDocument {
        JudgeDocument { overall: self.overall.clone(), windows: self.windows.clone() }
    }
}

/// The pipeline: with `times` (seconds, ascending) the rests are found and thinned, as
/// `magfit fit` does for a file with a time column; with `gyro` (an (N, 3) array-like of
/// rates) as well, the gyroscope-aided calibration.
fn calibrate_with(
    py: Python<'_>,
    points: Vec<Vector3<f64>>,
    times: Option<&Bound<'_, PyAny>>,
    gyro: Option<&Bound<'_, PyAny>>,
    gyro_units: &str,
    options: &magfit::Options,
) -> PyResult<magfit::Calibrated> {
    let (times, gyro) = match (times, gyro) {
        (None, None) => return Ok(py.detach(|| magfit::calibrate(points, options))),
        (Some(t), g) => (t, g),
        (None, Some(_)) => return Err(MagfitError::new_err("gyro= needs times= (seconds, one per sample)")),
    };
    let Some(gyro) = gyro else {
        let times: Vec<f64> =
            times.extract().map_err(|_| MagfitError::new_err("times must be a sequence of seconds"))?;
        if times.len() != points.len() {
            return Err(MagfitError::new_err(format!(
                "samples and times must have one row each: {} and {}",
                points.len(),
                times.len()
            )));
        }
        if let Some(k) = times.iter().position(|t| !t.is_finite()) {
            return Err(MagfitError::new_err(format!("times: sample {} is not a finite number", k + 1)));
        }
        return Ok(py.detach(|| magfit::pipeline::calibrate_timed(points, &times, options)));
    };
    let scale = match gyro_units {
        "rad/s" => 1.0,
        "deg/s" => std::f64::consts::PI / 180.0,
        other => return Err(MagfitError::new_err(format!("gyro_units: rad/s or deg/s, got {other:?}"))),
    };
    let times: Vec<f64> =
        times.extract().map_err(|_| MagfitError::new_err("times must be a sequence of seconds"))?;
    let rates: Vec<Vector3<f64>> = Samples::new(gyro)?.vectors().iter().map(|w| w * scale).collect();
    if times.len() != points.len() || rates.len() != points.len() {
        return Err(MagfitError::new_err(format!(
            "samples, times and gyro must have one row each: {}, {} and {}",
            points.len(),
            times.len(),
            rates.len()
        )));
    }
    if let Some(k) = times.iter().position(|t| !t.is_finite()) {
        return Err(MagfitError::new_err(format!("times: sample {} is not a finite number", k + 1)));
    }
    if let Some(k) = rates.iter().position(|w| !w.iter().all(|v| v.is_finite())) {
        return Err(MagfitError::new_err(format!("gyro: sample {} is not finite", k + 1)));
    }
    if let Some(k) = times.windows(2).position(|w| w[1].partial_cmp(&w[0]).is_none_or(|o| o.is_lt())) {
        return Err(MagfitError::new_err(format!("times do not increase at sample {}", k + 1)));
    }
    let g = magfit::pipeline::Gyro { times: &times, rates: &rates, options: Default::default() };
    Ok(py.detach(|| magfit::pipeline::calibrate_gyro(points, &g, options)))
}

/// `magfit.fit` of an array (see [`fit`]).
#[pyfunction]
#[pyo3(name = "_fit_array", signature = (samples, model="ellipsoid", refine=true, field=None, robust=true, max_error=0.01,
                    times=None, gyro=None, gyro_units="rad/s"))]
#[allow(clippy::too_many_arguments)]
fn fit_array(
    py: Python<'_>,
    samples: &Bound<'_, PyAny>,
    model: &str,
    refine: bool,
    field: Option<f64>,
    robust: bool,
    max_error: f64,
    times: Option<&Bound<'_, PyAny>>,
    gyro: Option<&Bound<'_, PyAny>>,
    gyro_units: &str,
) -> PyResult<Calibration> {
    let options = magfit::Options {
        model: self::model(model)?,
        refine,
        judge: judge_options(field, max_error)?,
        robust,
        ..magfit::Options::default()
    };
    let s = Samples::new(samples)?;
    let points = s.vectors().into_owned();
    let calibrated = calibrate_with(py, points, times, gyro, gyro_units, &options)?;
    let f = calibrated.fit().map_err(|e| error(e.clone()))?;
    let columns = ["x", "y", "z"].map(String::from);
    let report = FitReport::new("<python>", &columns, "an (N, 3) array", f, &calibrated.judgement);
    Ok(Calibration::fitted(report))
}

/// `magfit.judge` of an array (see [`judge`]).
#[pyfunction]
#[pyo3(name = "_judge_array", signature = (samples, window=None, field=None, max_error=0.01, robust=true, times=None, gyro=None,
                    gyro_units="rad/s"))]
#[allow(clippy::too_many_arguments)]
fn judge_array(
    py: Python<'_>,
    samples: &Bound<'_, PyAny>,
    window: Option<usize>,
    field: Option<f64>,
    max_error: f64,
    robust: bool,
    times: Option<&Bound<'_, PyAny>>,
    gyro: Option<&Bound<'_, PyAny>>,
    gyro_units: &str,
) -> PyResult<Judgement> {
    if window == Some(0) {
        return Err(MagfitError::new_err("window must be at least 1"));
    }
    let options = magfit::Options {
        judge: judge_options(field, max_error)?,
        robust,
        window,
        ..magfit::Options::default()
    };
    let s = Samples::new(samples)?;
    let points = s.vectors().into_owned();
    if let Some(i) = points.iter().position(|h| !(h.x.is_finite() && h.y.is_finite() && h.z.is_finite())) {
        return Err(error(magfit::Error::NonFinite { index: i }));
    }
    let calibrated = calibrate_with(py, points, times, gyro, gyro_units, &options)?;
    Ok(Judgement {
        overall: JudgementJson::new(&calibrated.judgement),
        windows: calibrated.windows.iter().map(JudgementJson::new).collect(),
    })
}

/// Fit a calibration to samples, an (N, 3) array-like in any units.
///
/// As `magfit fit`: a robust fit that leaves out glitches, spikes and disturbed stretches
/// (``robust=False`` fits every sample), refined geometrically unless ``refine=False``,
/// and judged. ``field`` scales the matrix so that |calibrated| equals it. With ``times``
/// (seconds), as ``magfit fit`` of a file with a time column: the rests thinned and
/// compared (``rests`` in ``to_dict()``). With ``gyro`` as well (an (N, 3) array-like of
/// angular rates, ``gyro_units`` rad/s or deg/s), as ``magfit fit --gyro``: calibrated with
/// the gyroscope (`gyro` attribute).
///
/// >>> import magfit, numpy as np
/// >>> samples, truth = magfit.simulate(samples=500, coverage="full", seed=1)
/// >>> cal = magfit.fit(samples)
/// >>> cal.verdict
/// 'accept'
/// >>> bool(magfit.vector_error(cal, truth) < 0.01)
/// True
///
/// Of a :class:`Recording` (``magfit.read``), the analysis ``magfit fit`` does, with the
/// options of ``magfit fit`` under their names in snake_case (``units="uT"``,
/// ``attitude=True``, ``orientation="q_w,q_x,q_y,q_z"``, …): returns a :class:`Report`
/// whose ``to_json()`` is ``magfit fit --format json``'s document.
#[pyfunction]
#[pyo3(signature = (samples, *args, **options))]
fn fit<'py>(
    py: Python<'py>,
    samples: &Bound<'py, PyAny>,
    args: &Bound<'py, PyTuple>,
    options: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyAny>> {
    match samples.downcast::<analysis::Recording>() {
        Ok(recording) => {
            analysis::no_positional(args, "fit")?;
            Ok(Bound::new(py, analysis::fit(py, recording.get(), options)?)?.into_any())
        }
        Err(_) => array_call(py, "_fit_array", samples, args, options),
    }
}

/// Judge whether samples are good enough to calibrate from, and where to rotate next.
///
/// As `magfit judge`: the whole (on a robust fit unless ``robust=False``) and, with
/// ``window=N``, consecutive windows of N samples; with ``gyro`` and ``times`` as in
/// :func:`fit`. Raises only for input that is not samples; data no calibration fits are
/// judged "reject" with the reason.
///
/// >>> import magfit
/// >>> samples, _ = magfit.simulate(samples=400, coverage="cap:60", seed=2)
/// >>> j = magfit.judge(samples)
/// >>> j.verdict, j.missing_directions[0]["direction"].shape
/// ('reject', (3,))
///
/// Of a :class:`Recording`, the analysis ``magfit judge`` does, with its options under
/// their names in snake_case (``window=N``, ``units``, ``vehicle``, …): returns a
/// :class:`Report` whose ``to_json()`` is ``magfit judge --format json``'s document.
#[pyfunction]
#[pyo3(signature = (samples, *args, **options))]
fn judge<'py>(
    py: Python<'py>,
    samples: &Bound<'py, PyAny>,
    args: &Bound<'py, PyTuple>,
    options: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyAny>> {
    match samples.downcast::<analysis::Recording>() {
        Ok(recording) => {
            analysis::no_positional(args, "judge")?;
            Ok(Bound::new(py, analysis::judge(py, recording.get(), options)?)?.into_any())
        }
        Err(_) => array_call(py, "_judge_array", samples, args, options),
    }
}

/// The array form of `fit` or `judge`, called with the arguments as given.
fn array_call<'py>(
    py: Python<'py>,
    name: &str,
    samples: &Bound<'py, PyAny>,
    args: &Bound<'py, PyTuple>,
    options: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyAny>> {
    let function = py.import("magfit")?.getattr(name)?;
    let mut all = vec![samples.clone()];
    all.extend(args.iter());
    function.call(PyTuple::new(py, all)?, options)
}

/// Simulate a rotating, distorted sensor: returns ``(samples, truth)``, samples an (N, 3)
/// array and truth a dict with the distortion (``field``, ``w``, ``offset``: raw =
/// field · w · u + offset) and ``calibration``, the Calibration that undoes it.
///
/// ``coverage``: full, walk, cap:DEG, band:DEG, circles:K or plane. ``correlation``,
/// ``wander`` (with ``wander_time``), ``misfit`` and ``quantum`` give the residuals of
/// real recordings (see `magfit simulate --help`).
#[pyfunction]
#[pyo3(signature = (samples=1000, coverage="walk", field=50.0, noise=0.5, inclination=60.0, seed=1,
    random_distortion=true, correlation=0.0, wander=0.0, wander_time=200.0, misfit=0.0, quantum=0.0))]
#[allow(clippy::too_many_arguments)]
fn simulate<'py>(
    py: Python<'py>,
    samples: usize,
    coverage: &str,
    field: f64,
    noise: f64,
    inclination: f64,
    seed: u64,
    random_distortion: bool,
    correlation: f64,
    wander: f64,
    wander_time: f64,
    misfit: f64,
    quantum: f64,
) -> PyResult<(Bound<'py, PyArray2<f64>>, Bound<'py, PyDict>)> {
    use magfit_lab::sim::{Coverage, Random, Realism, Simulation};
    let coverage: Coverage =
        coverage.parse().map_err(|m: &str| MagfitError::new_err(format!("coverage: {m}")))?;
    if !(field.is_finite() && field > 0.0 && noise.is_finite() && noise >= 0.0 && samples > 0) {
        return Err(MagfitError::new_err(
            "field must be positive, noise zero or positive, samples at least 1",
        ));
    }
    if !((-90.0..=90.0).contains(&inclination)
        && (0.0..1.0).contains(&correlation)
        && wander >= 0.0
        && misfit >= 0.0
        && quantum >= 0.0
        && wander_time >= 1.0)
    {
        return Err(MagfitError::new_err(
            "inclination must be within ±90°, correlation in [0, 1), wander, misfit and quantum zero or positive, wander_time at least 1",
        ));
    }
    let mut sim = Simulation::new(coverage, samples, seed);
    sim.field = field;
    sim.noise = noise;
    sim.inclination_deg = inclination;
    sim.realism = Realism { correlation, wander, wander_time, misfit, drift: 0.0, quantum };
    if random_distortion {
        // The command line's stream: `magfit simulate --random-distortion` gives the same.
        sim.parts = magfit_lab::sim::random_distortion(&mut Random::new(seed ^ 0x6d61_6766_6974), field);
    }
    let out = py.detach(|| sim.run());
    let flat: Vec<f64> = out.samples.iter().flat_map(|h| [h.x, h.y, h.z]).collect();
    let array = PyArray1::from_vec(py, flat).reshape([out.samples.len(), 3])?;
    let d = out.distortion;
    let truth = PyDict::new(py);
    truth.set_item("field", d.field)?;
    let rows: Vec<Vec<f64>> = (0..3).map(|r| (0..3).map(|c| d.w[(r, c)]).collect()).collect();
    truth.set_item("w", PyArray2::from_vec2(py, &rows)?)?;
    truth.set_item("offset", PyArray1::from_slice(py, d.offset.as_slice()))?;
    let exact = out.calibration;
    let doc = serde_json::json!({
        "offset": [exact.offset.x, exact.offset.y, exact.offset.z],
        "matrix": (0..3).map(|r| (0..3).map(|c| exact.matrix[(r, c)]).collect::<Vec<f64>>()).collect::<Vec<_>>(),
        "field": exact.field,
    });
    let calibration =
        Calibration { calibration: exact, summary: Summary::default(), document: Document::Read(doc) };
    truth.set_item("calibration", calibration)?;
    Ok((array, truth))
}

/// The full-sphere vector error ε of a calibration against a truth: the dict `simulate`
/// returns, or another Calibration (then ε between the two). 0.01 is about 0.6° of heading.
#[pyfunction]
fn vector_error(calibration: &Calibration, truth: &Bound<'_, PyAny>) -> PyResult<f64> {
    let distortion = if let Ok(other) = truth.downcast::<Calibration>() {
        magfit::Distortion::undone_by(&other.get().calibration)
    } else {
        let get =
            |k: &str| truth.get_item(k).map_err(|_| MagfitError::new_err(format!("truth has no {k:?}")));
        let field: f64 = get("field")?.extract()?;
        let w: Vec<Vec<f64>> = get("w")?.call_method0("tolist")?.extract()?;
        let offset: Vec<f64> = get("offset")?.call_method0("tolist")?.extract()?;
        if w.len() != 3 || w.iter().any(|r| r.len() != 3) || offset.len() != 3 {
            return Err(MagfitError::new_err("truth: w must be 3 × 3 and offset 3 long"));
        }
        magfit::Distortion {
            field,
            w: Matrix3::from_fn(|r, c| w[r][c]),
            offset: Vector3::new(offset[0], offset[1], offset[2]),
        }
    };
    Ok(magfit::vector_error(&calibration.calibration, &distortion))
}

#[pymodule]
#[pyo3(name = "magfit")]
fn magfit_module(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add_function(wrap_pyfunction!(fit, m)?)?;
    m.add_function(wrap_pyfunction!(judge, m)?)?;
    m.add_function(wrap_pyfunction!(fit_array, m)?)?;
    m.add_function(wrap_pyfunction!(judge_array, m)?)?;
    m.add_function(wrap_pyfunction!(analysis::read, m)?)?;
    m.add_class::<analysis::Recording>()?;
    m.add_class::<analysis::Magnetometer>()?;
    m.add_class::<analysis::Report>()?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(vector_error, m)?)?;
    m.add_class::<Calibration>()?;
    m.add_class::<Judgement>()?;
    m.add("MagfitError", py.get_type::<MagfitError>())?;
    m.add("InputError", py.get_type::<InputError>())?;
    m.add("TooFewSamplesError", py.get_type::<TooFewSamplesError>())?;
    m.add("DegenerateError", py.get_type::<DegenerateError>())?;
    m.add("CalibrationError", py.get_type::<CalibrationError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
