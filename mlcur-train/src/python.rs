//! The Python package's native module, `mlcur._native` (the `python` feature; maturin builds
//! it from `pyproject.toml`). It is thin: numpy arrays in, the library's functions, numpy
//! arrays out. The scikit-learn style estimators are Python, in `python/mlcur/`.
//!
//! Errors carry the library's messages, as the CLI prints them: bad inputs raise
//! `ValueError`, failed reads and writes `OSError`. Fits release the GIL.

// PyO3's macros expand to unsafe FFI glue; the module's own code has none.
#![allow(unsafe_code)]

mod networks;

use std::path::Path;

use faer::Mat;
use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3, PyReadonlyArrayDyn};
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;

use crate::data::{Demonstration, SampleSet};
use crate::predict::{Choice, Predictions, predict_all, trajectories};
use crate::promp_fit::{BasisSpec, ProjectionParams, project};
use crate::{
    Ablation, Alpha, CommonParams, EmParams, Init, MixtureModel, MlCurParams, Overcommit,
    TrainError, em, mlcur,
};

/// The CLI's allocator for the module's Rust code too (see the `mimalloc` feature): a fit's
/// per-iteration buffers cost measurably more under glibc's malloc.
#[cfg(feature = "mimalloc")]
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn err(e: TrainError) -> PyErr {
    // `{:#}`-style: the message and every source, as the CLI's `error:` line shows them, with
    // the CLI's names for parameters as the estimators spell them.
    let mut message = match &e {
        TrainError::InvalidParameter { name, reason } => {
            format!("invalid parameter {}: {}", parameter(name), pythonic(reason))
        }
        _ => pythonic(&e.to_string()),
    };
    let mut source = std::error::Error::source(&e);
    while let Some(s) = source {
        message.push_str(&format!(": {s}"));
        source = s.source();
    }
    match e {
        TrainError::Io { .. } => PyOSError::new_err(message),
        _ => PyValueError::new_err(message),
    }
}

/// A parameter as the estimators name it, from the CLI's name for it (`n-eff` is `n_eff`).
fn parameter(cli: &str) -> String {
    match cli {
        "components" => "n_components".into(),
        "adjust-n-eff" => "adjust_n_eff=True".into(),
        other => other.replace('-', "_"),
    }
}

/// A library message as a Python user reads it: Python has no flags, so the CLI's flags in a
/// hint become the estimators' parameters (`--n-eff 45` reads `n_eff=45`) and the CLI's
/// memory flag the package's function.
fn pythonic(message: &str) -> String {
    let message = message
        .replace("--max-memory, or mlcur_train::memory::set_limit", "mlcur.set_max_memory")
        .replace("--method em or mlcur", "mlcur.EM or mlcur.MlCur");
    let mut out = String::with_capacity(message.len());
    let mut rest = message.as_str();
    while let Some(at) = rest.find("--") {
        out.push_str(&rest[..at]);
        let after = &rest[at + 2..];
        let len = after
            .bytes()
            .take_while(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || *c == b'-')
            .count();
        let flag = after[..len].trim_end_matches('-');
        // A flag starts a word ("a--b" in a file name is not one).
        let starts_word = out.chars().last().is_none_or(|c| c.is_whitespace() || c == '(');
        if !starts_word || !flag.starts_with(|c: char| c.is_ascii_lowercase()) {
            out.push_str("--");
            rest = after;
            continue;
        }
        let name = parameter(flag);
        rest = &after[flag.len()..];
        // A value after the flag is the parameter's: "--n-eff 45" reads "n_eff=45".
        let value = rest.strip_prefix(' ').map_or(0, |v| {
            v.bytes().take_while(|c| c.is_ascii_digit() || *c == b'.' || *c == b'%').count()
        });
        out.push_str(&name);
        if value > 0 && !name.contains('=') {
            out.push('=');
            out.push_str(&rest[1..1 + value]);
            rest = &rest[1 + value..];
        }
    }
    out.push_str(rest);
    out
}

/// Sets the memory limit reading, projection and fitting check their estimates against: bytes,
/// or a size such as "8G"; `None` restores the default (75 % of physical memory).
#[pyfunction]
#[pyo3(signature = (limit = None))]
fn set_max_memory(limit: Option<&Bound<'_, PyAny>>) -> PyResult<()> {
    let bytes = match limit {
        None => None,
        Some(v) => Some(match v.extract::<u64>() {
            Ok(b) => b,
            Err(_) => crate::memory::parse_size(&v.str()?.to_string_lossy()).map_err(err)?,
        }),
    };
    crate::memory::set_limit(bytes).map_err(err)
}

/// `__reduce__` of a native model: rebuilt by its class's `from_bytes` from its file's bytes.
fn pickled<'py>(
    slf: &Bound<'py, PyAny>,
    bytes: &[u8],
) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, pyo3::types::PyBytes>,))> {
    let from_bytes = slf.get_type().getattr("from_bytes")?;
    Ok((from_bytes, (pyo3::types::PyBytes::new(slf.py(), bytes),)))
}

fn value_error(m: impl Into<String>) -> PyErr {
    PyValueError::new_err(m.into())
}

/// A float64 array of `ndim` dimensions as its shape and values (row-major), or a
/// `ValueError` naming the argument.
fn array(
    a: &PyReadonlyArrayDyn<'_, f64>,
    name: &str,
    ndim: usize,
) -> PyResult<(Vec<usize>, Vec<f64>)> {
    let shape = a.as_array().shape().to_vec();
    if shape.len() != ndim {
        return Err(value_error(format!(
            "{name} has shape {shape:?}, expected {ndim}-D{}",
            match (ndim, shape.len()) {
                (2, 1) => format!(" (rows x columns; one column: {name}.reshape(-1, 1))"),
                (2, _) => " (rows x columns)".into(),
                _ => String::new(),
            }
        )));
    }
    Ok((shape, a.as_array().iter().copied().collect()))
}

fn matrix(a: &PyReadonlyArrayDyn<'_, f64>, name: &str) -> PyResult<Mat<f64>> {
    let (shape, v) = array(a, name, 2)?;
    let (n, c) = (shape[0], shape[1]);
    Ok(Mat::from_fn(n, c, |i, j| v[i * c + j]))
}

/// The source that errors about arrays passed from Python name.
const ARRAYS: &str = "arrays";

fn sample_set(
    contexts: &PyReadonlyArrayDyn<'_, f64>,
    samples: &PyReadonlyArrayDyn<'_, f64>,
) -> PyResult<SampleSet> {
    SampleSet::new(matrix(contexts, "contexts")?, matrix(samples, "weights")?, Path::new(ARRAYS))
        .map_err(err)
}

fn choice(rule: &str, seed: u64) -> PyResult<Choice> {
    match rule {
        "mode" => Ok(Choice::Mode),
        "peak" => Ok(Choice::Peak),
        "sample" => Ok(Choice::Sample { seed }),
        _ => Err(value_error(format!("rule '{rule}': give 'mode', 'peak' or 'sample'"))),
    }
}

fn scalar(s: &str) -> PyResult<mlcur_core::ScalarType> {
    match s {
        "f32" => Ok(mlcur_core::ScalarType::F32),
        "f64" => Ok(mlcur_core::ScalarType::F64),
        _ => Err(value_error(format!("scalar '{s}': give 'f32' or 'f64'"))),
    }
}

fn mat2<'py>(py: Python<'py>, m: &Mat<f64>) -> Bound<'py, PyArray2<f64>> {
    let v = crate::predict::row_major(m);
    // The shape is the matrix's own.
    Array2::from_shape_vec((m.nrows(), m.ncols()), v)
        .unwrap_or_else(|_| Array2::zeros((0, 0)))
        .into_pyarray(py)
}

type PredictionArrays<'py> =
    (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray1<i64>>, Bound<'py, PyArray2<f64>>);

fn prediction_arrays<'py>(py: Python<'py>, p: &Predictions) -> PredictionArrays<'py> {
    let component: Vec<i64> = p.component.iter().map(|&c| c as i64).collect();
    (mat2(py, &p.weights), Array1::from_vec(component).into_pyarray(py), mat2(py, &p.gating))
}

type TrajectoryArrays<'py> = (
    Bound<'py, PyArray3<f64>>,
    Bound<'py, PyArray3<f64>>,
    Bound<'py, PyArray1<f64>>,
    PredictionArrays<'py>,
);

/// (positions N x T x D, velocities N x T x D, times T, the predictions played).
fn trajectory_arrays<'py>(
    py: Python<'py>,
    t: crate::predict::Trajectories,
) -> TrajectoryArrays<'py> {
    let shape = (t.predictions.component.len(), t.steps, t.joints);
    // The shape is the trajectories' own.
    let cube =
        |v: Vec<f64>| Array3::from_shape_vec(shape, v).unwrap_or_else(|_| Array3::zeros((0, 0, 0)));
    let times = Array1::from_vec(t.times()).into_pyarray(py);
    let predictions = prediction_arrays(py, &t.predictions);
    (cube(t.positions).into_pyarray(py), cube(t.velocities).into_pyarray(py), times, predictions)
}

/// A model: a mixture of linear experts as a model file holds it.
#[derive(Debug)]
#[pyclass(module = "mlcur._native", frozen)]
pub struct Model {
    inner: MixtureModel,
}

impl Model {
    fn log_likelihoods(
        &self,
        py: Python<'_>,
        contexts: &PyReadonlyArrayDyn<'_, f64>,
        weights: &PyReadonlyArrayDyn<'_, f64>,
    ) -> PyResult<Vec<f64>> {
        let set = sample_set(contexts, weights)?;
        if set.context_dim() != self.inner.context_dim || set.sample_dim() != self.inner.output_dim
        {
            return Err(value_error(format!(
                "the model maps {} -> {} dimensions, the data has {} -> {}",
                self.inner.context_dim,
                self.inner.output_dim,
                set.context_dim(),
                set.sample_dim()
            )));
        }
        let ll = py.detach(|| self.inner.log_likelihood(&set.contexts, &set.samples));
        ll.ok_or_else(|| {
            value_error(
                "the model has no expert covariances (saved without them), so it has no likelihood",
            )
        })
    }
}

#[pymethods]
impl Model {
    /// Reads a model file of either scalar type.
    #[staticmethod]
    fn load(path: std::path::PathBuf) -> PyResult<Model> {
        Ok(Model { inner: MixtureModel::load(&path).map_err(err)? })
    }

    /// Decodes model file bytes.
    #[staticmethod]
    fn from_bytes(bytes: &[u8]) -> PyResult<Model> {
        MixtureModel::from_bytes(bytes)
            .map(|inner| Model { inner })
            .map_err(|e| value_error(format!("model bytes: {e}")))
    }

    /// Pickling (`pickle`, `joblib`, `copy.deepcopy`, process pools): the f64 model file,
    /// which holds the whole model, so the copy predicts bit for bit as the original.
    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
    ) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, pyo3::types::PyBytes>,))> {
        let bytes = slf.get().inner.to_bytes(mlcur_core::ScalarType::F64).map_err(err)?;
        pickled(slf.as_any(), &bytes)
    }

    /// The model file's bytes.
    #[pyo3(signature = (scalar = "f64", covariance = true))]
    fn to_bytes(&self, scalar: &str, covariance: bool) -> PyResult<Vec<u8>> {
        let t = self::scalar(scalar)?;
        let m =
            if covariance { self.inner.clone() } else { self.inner.clone().without_covariance() };
        m.to_bytes(t).map_err(err)
    }

    /// Writes the model file atomically (a temporary file beside it, then renamed).
    #[pyo3(signature = (path, scalar = "f64", covariance = true))]
    fn save(&self, path: std::path::PathBuf, scalar: &str, covariance: bool) -> PyResult<()> {
        let bytes = self.to_bytes(scalar, covariance)?;
        crate::output::check_target(&path).map_err(err)?;
        crate::write_atomically(&path, &bytes).map_err(err)
    }

    /// (weights N x W, component N, gating N x K) for contexts N x C.
    #[pyo3(signature = (contexts, rule = "mode", seed = 0))]
    fn predict<'py>(
        &self,
        py: Python<'py>,
        contexts: PyReadonlyArrayDyn<'py, f64>,
        rule: &str,
        seed: u64,
    ) -> PyResult<PredictionArrays<'py>> {
        let c = matrix(&contexts, "contexts")?;
        let choice = choice(rule, seed)?;
        let p = py.detach(|| predict_all(&self.inner, &c, choice)).map_err(err)?;
        Ok(prediction_arrays(py, &p))
    }

    /// (positions N x T x D, velocities N x T x D, times T, weights, component, gating).
    #[pyo3(signature = (contexts, steps, duration = None, rule = "mode", seed = 0))]
    fn trajectories<'py>(
        &self,
        py: Python<'py>,
        contexts: PyReadonlyArrayDyn<'py, f64>,
        steps: usize,
        duration: Option<f64>,
        rule: &str,
        seed: u64,
    ) -> PyResult<TrajectoryArrays<'py>> {
        let c = matrix(&contexts, "contexts")?;
        let choice = choice(rule, seed)?;
        let t =
            py.detach(|| trajectories(&self.inner, &c, steps, duration, choice)).map_err(err)?;
        Ok(trajectory_arrays(py, t))
    }

    /// ln p(w|c) of every row (needs the expert covariances).
    fn log_likelihood<'py>(
        &self,
        py: Python<'py>,
        contexts: PyReadonlyArrayDyn<'py, f64>,
        weights: PyReadonlyArrayDyn<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let ll = self.log_likelihoods(py, &contexts, &weights)?;
        Ok(Array1::from_vec(ll).into_pyarray(py))
    }

    /// The mean ln p(w|c) of the rows, summed in order as `mlcur-train eval` does.
    fn score(
        &self,
        py: Python<'_>,
        contexts: PyReadonlyArrayDyn<'_, f64>,
        weights: PyReadonlyArrayDyn<'_, f64>,
    ) -> PyResult<f64> {
        Ok(crate::scores::mean(&self.log_likelihoods(py, &contexts, &weights)?))
    }

    /// Components K.
    #[getter]
    fn n_components(&self) -> usize {
        self.inner.components()
    }

    /// Context dimension C.
    #[getter]
    fn context_dim(&self) -> usize {
        self.inner.context_dim
    }

    /// Output dimension W.
    #[getter]
    fn output_dim(&self) -> usize {
        self.inner.output_dim
    }

    /// "context" (ML-Cur) or "softmax" (EM).
    #[getter]
    fn gating(&self) -> &'static str {
        match self.inner.gating {
            crate::GatingModel::Context { .. } => "context",
            crate::GatingModel::Softmax { .. } => "softmax",
        }
    }

    /// Whether the expert covariances are stored.
    #[getter]
    fn has_covariance(&self) -> bool {
        self.inner.experts.iter().all(|e| e.covariance_cholesky.is_some())
    }

    /// The ProMP as a dict (joints, centres, width, duration), or None for a vector model.
    #[getter]
    fn promp<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, pyo3::types::PyDict>>> {
        promp_dict(py, self.inner.promp.as_ref())
    }
}

/// A model's ProMP as the dict both model classes give.
fn promp_dict<'py>(
    py: Python<'py>,
    promp: Option<&crate::ProMpSettings>,
) -> PyResult<Option<Bound<'py, pyo3::types::PyDict>>> {
    let Some(p) = promp else { return Ok(None) };
    let d = pyo3::types::PyDict::new(py);
    d.set_item("joints", p.joints)?;
    d.set_item("centres", p.centres.clone())?;
    d.set_item("width", p.width)?;
    d.set_item("duration", p.duration)?;
    Ok(Some(d))
}

/// Demonstrations from numpy: `trajectories` N x T x D, or stacked (sum T_i) x D with
/// `lengths`; `timestamps` (same rows) if recorded.
fn demonstrations(
    trajectories: &PyReadonlyArrayDyn<'_, f64>,
    contexts: &PyReadonlyArrayDyn<'_, f64>,
    lengths: Option<Vec<i64>>,
    timestamps: Option<PyReadonlyArrayDyn<'_, f64>>,
) -> PyResult<Vec<Demonstration>> {
    let c = matrix(contexts, "contexts")?;
    let shape = trajectories.as_array().shape().to_vec();
    let values: Vec<f64> = trajectories.as_array().iter().copied().collect();
    let (d, lengths) = match (shape.as_slice(), lengths) {
        (&[n, t, d], None) => (d, vec![t; n]),
        (&[_, _, _], Some(_)) => {
            return Err(value_error(
                "trajectories is 3-D (n_demos, T, D), equal lengths: drop lengths, or stack \
                 demonstrations of different lengths as (sum T_i, D) with their lengths",
            ));
        }
        (&[_, d], Some(l)) => {
            let l: Vec<usize> = l
                .iter()
                .enumerate()
                .map(|(i, &v)| {
                    usize::try_from(v).ok().filter(|&v| v >= 1).ok_or_else(|| {
                        value_error(format!("lengths: row {i} is {v}, expected a count >= 1"))
                    })
                })
                .collect::<PyResult<_>>()?;
            (d, l)
        }
        (&[_, _], None) => {
            return Err(value_error(
                "trajectories is 2-D: give lengths (one per demonstration), or a 3-D array \
                 (n_demos, T, D) of equal lengths",
            ));
        }
        (s, _) => {
            return Err(value_error(format!(
                "trajectories has shape {s:?}: give (n_demos, T, D), or (sum T_i, D) with lengths"
            )));
        }
    };
    if lengths.len() != c.nrows() {
        return Err(value_error(format!(
            "{} demonstrations but {} contexts: every demonstration needs its context",
            lengths.len(),
            c.nrows()
        )));
    }
    let total: usize = lengths.iter().sum();
    if total * d != values.len() {
        return Err(value_error(format!(
            "lengths sum to {total}, trajectories has {} rows",
            values.len() / d.max(1)
        )));
    }
    let stamps = match &timestamps {
        Some(t) => {
            let v: Vec<f64> = t.as_array().iter().copied().collect();
            if v.len() != total {
                return Err(value_error(format!(
                    "{} timestamps for {total} trajectory rows",
                    v.len()
                )));
            }
            Some(v)
        }
        None => None,
    };
    let mut start = 0;
    let mut demos = Vec::with_capacity(lengths.len());
    for (i, &len) in lengths.iter().enumerate() {
        demos.push(Demonstration {
            trajectory: Mat::from_fn(len, d, |t, j| values[(start + t) * d + j]),
            timestamps: stamps.as_ref().map(|s| s[start..start + len].to_vec()),
            context: (0..c.ncols()).map(|j| c[(i, j)]).collect(),
        });
        start += len;
    }
    crate::data::check_demos(Path::new(ARRAYS), &demos).map_err(err)?;
    Ok(demos)
}

/// The ProMP projection of demonstrations: (weights N x W, contexts N x C, the projection
/// as an opaque handle for `fit`, reconstruction RMSE).
#[pyfunction]
#[pyo3(signature = (trajectories, contexts, lengths = None, timestamps = None, basis = 20,
    basis_margin = 0.05, bandwidth_factor = 2.0, ridge = 1e-6, sample_period = None))]
#[allow(clippy::too_many_arguments, clippy::type_complexity)]
fn project_demos<'py>(
    py: Python<'py>,
    trajectories: PyReadonlyArrayDyn<'py, f64>,
    contexts: PyReadonlyArrayDyn<'py, f64>,
    lengths: Option<Vec<i64>>,
    timestamps: Option<PyReadonlyArrayDyn<'py, f64>>,
    basis: usize,
    basis_margin: f64,
    bandwidth_factor: f64,
    ridge: f64,
    sample_period: Option<f64>,
) -> PyResult<(Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<f64>>, ProMpHandle, f64)> {
    let demos = demonstrations(&trajectories, &contexts, lengths, timestamps)?;
    let params = ProjectionParams {
        basis: BasisSpec { count: basis, margin: basis_margin, bandwidth_factor },
        ridge,
        sample_period,
    };
    let p = py.detach(|| project(&demos, &params)).map_err(err)?;
    let rmse = p.rmse_overall();
    Ok((
        mat2(py, &p.samples.samples),
        mat2(py, &p.samples.contexts),
        ProMpHandle { settings: p.settings },
        rmse,
    ))
}

/// The ProMP settings a projection used, to store with a model fitted on its weights.
#[derive(Debug)]
#[pyclass(module = "mlcur._native", frozen)]
pub struct ProMpHandle {
    settings: crate::ProMpSettings,
}

fn ablation(names: &[String]) -> PyResult<Ablation> {
    let mut a = Ablation::default();
    for n in names {
        match n.as_str() {
            "no-data-weights" => a.no_data_weights = true,
            "no-context-components" => a.no_context_components = true,
            "no-responsibilities" => a.no_responsibilities = true,
            _ => {
                return Err(value_error(format!(
                    "ablation '{n}': give no-data-weights, no-context-components or \
                     no-responsibilities"
                )));
            }
        }
    }
    Ok(a)
}

/// Fits ML-Cur ("mlcur") or EM ("em") with the CLI's parameters and defaults. Returns (model,
/// the fit report as JSON, the curriculum weights N x K or None).
#[pyfunction]
#[pyo3(signature = (method, contexts, weights, n_components, n_eff = None, alpha = None,
    adjust_n_eff = false, max_iter = 50, tol = 1e-6, n_init = None, init = None, seed = 0,
    reg_covar = 1e-6, ablation = Vec::new(), gating = None, gating_l2 = 1e-3, covariance = true,
    promp = None))]
#[allow(clippy::too_many_arguments, clippy::type_complexity)]
fn fit<'py>(
    py: Python<'py>,
    method: &str,
    contexts: PyReadonlyArrayDyn<'py, f64>,
    weights: PyReadonlyArrayDyn<'py, f64>,
    n_components: usize,
    n_eff: Option<String>,
    alpha: Option<f64>,
    adjust_n_eff: bool,
    max_iter: usize,
    tol: f64,
    n_init: Option<usize>,
    init: Option<String>,
    seed: u64,
    reg_covar: f64,
    ablation: Vec<String>,
    gating: Option<String>,
    gating_l2: f64,
    covariance: bool,
    promp: Option<PyRef<'py, ProMpHandle>>,
) -> PyResult<(Model, String, Option<Bound<'py, PyArray2<f64>>>)> {
    let set = sample_set(&contexts, &weights)?;
    let defaults = MlCurParams::new(n_components).common;
    let common = CommonParams {
        n_components,
        max_iter,
        tol,
        n_init: n_init.unwrap_or(defaults.n_init),
        init: match init {
            Some(s) => s.parse::<Init>().map_err(err)?,
            None => defaults.init,
        },
        seed,
        reg_covar,
        store_covariance: covariance,
    };
    let (mut model, mut report, curricula) = match method {
        "mlcur" => {
            let alpha = match (alpha, n_eff) {
                (Some(_), Some(_)) => {
                    return Err(value_error(
                        "alpha sets a static alpha and n_eff tunes it: give one",
                    ));
                }
                (Some(v), None) => Alpha::Static(v),
                (None, Some(s)) => Alpha::Auto(s.parse().map_err(err)?),
                (None, None) => MlCurParams::new(n_components).alpha,
            };
            let params = MlCurParams { common, ..MlCurParams::new(n_components) }
                .alpha(alpha)
                .overcommit(if adjust_n_eff { Overcommit::Adjust } else { Overcommit::Error })
                .ablation(self::ablation(&ablation)?)
                .gating(match gating {
                    Some(g) => g.parse().map_err(err)?,
                    None => crate::DEFAULT_GATING,
                })
                .check()
                .map_err(err)?;
            let f = py.detach(|| mlcur::fit(&set, &params)).map_err(err)?;
            (f.model, f.report, Some(f.weights))
        }
        "em" => {
            let params = EmParams { common, ..EmParams::new(n_components) }
                .gating_l2(gating_l2)
                .check()
                .map_err(err)?;
            let f = py.detach(|| em::fit(&set, &params)).map_err(err)?;
            (f.model, f.report, None)
        }
        _ => return Err(value_error(format!("method '{method}': give 'mlcur' or 'em'"))),
    };
    if let Some(p) = promp {
        model.promp = Some(p.settings.clone());
    }
    report.warnings = report.warnings.iter().map(|w| pythonic(w)).collect();
    let json = serde_json::to_string(&report).map_err(|e| value_error(e.to_string()))?;
    let curricula = curricula.map(|w| {
        let rows = w.rows();
        let n = rows.first().map_or(0, Vec::len);
        mat2(py, &Mat::from_fn(n, rows.len(), |i, o| rows[o][i]))
    });
    Ok((Model { inner: model }, json, curricula))
}

/// k-nearest-neighbour predictions: the mean of the k training samples whose contexts are
/// nearest each context.
#[pyfunction]
fn knn_predict<'py>(
    py: Python<'py>,
    train_contexts: PyReadonlyArrayDyn<'py, f64>,
    train_weights: PyReadonlyArrayDyn<'py, f64>,
    k: usize,
    contexts: PyReadonlyArrayDyn<'py, f64>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let set = sample_set(&train_contexts, &train_weights)?;
    let knn = crate::knn::Knn::fit(&set, k).map_err(err)?;
    let c = matrix(&contexts, "contexts")?;
    if c.ncols() != set.context_dim() {
        return Err(value_error(format!(
            "contexts have {} columns, the training contexts {}",
            c.ncols(),
            set.context_dim()
        )));
    }
    let out = py.detach(|| knn.predict_all(&c));
    Ok(mat2(py, &out))
}

#[pymodule]
#[pyo3(name = "_native")]
fn native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Model>()?;
    m.add_class::<ProMpHandle>()?;
    m.add_function(wrap_pyfunction!(project_demos, m)?)?;
    m.add_function(wrap_pyfunction!(fit, m)?)?;
    m.add_function(wrap_pyfunction!(knn_predict, m)?)?;
    m.add_function(wrap_pyfunction!(set_max_memory, m)?)?;
    m.add_class::<networks::NetworkModel>()?;
    m.add_function(wrap_pyfunction!(networks::fit_eim, m)?)?;
    m.add_function(wrap_pyfunction!(networks::fit_network, m)?)?;
    m.add_function(wrap_pyfunction!(networks::is_host_model, m)?)?;
    m.add("DEFAULT_N_INIT", crate::DEFAULT_N_INIT)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
