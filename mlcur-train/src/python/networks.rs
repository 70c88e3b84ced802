//! The network learners and EIM in the native module: `fit_eim` gives a mixture (a
//! [`Model`]), `fit_network` a host model ([`NetworkModel`]: an MDN or a flow).

use numpy::ndarray::Array1;
use numpy::{IntoPyArray, PyArray1, PyReadonlyArrayDyn};
use pyo3::prelude::*;

use super::{
    Model, PredictionArrays, ProMpHandle, TrajectoryArrays, choice, err, matrix, pickled,
    prediction_arrays, sample_set, trajectory_arrays, value_error,
};
use crate::nn::{EimParams, FlowParams, HostModel, MdnParams, NetParams, eim, flow, mdn};
use crate::predict::play_predictions;

/// The network options shared by the learners; `None` keeps the learner's default.
#[allow(clippy::too_many_arguments)]
fn net_params(
    defaults: NetParams,
    hidden: Option<Vec<usize>>,
    learning_rate: Option<f64>,
    weight_decay: Option<f64>,
    epochs: Option<usize>,
    batch_size: Option<usize>,
    validation: Option<f64>,
    patience: Option<usize>,
    seed: u64,
) -> NetParams {
    NetParams {
        hidden: hidden.unwrap_or(defaults.hidden),
        learning_rate: learning_rate.unwrap_or(defaults.learning_rate),
        weight_decay: weight_decay.unwrap_or(defaults.weight_decay),
        epochs: epochs.unwrap_or(defaults.epochs),
        batch_size: batch_size.unwrap_or(defaults.batch_size),
        validation: validation.unwrap_or(defaults.validation),
        patience: patience.unwrap_or(defaults.patience),
        seed,
    }
}

fn json(v: &impl serde::Serialize) -> PyResult<String> {
    serde_json::to_string(v).map_err(|e| value_error(e.to_string()))
}

/// Fits EIM with the CLI's defaults. Returns (model, the per-iteration trace as JSON).
#[pyfunction]
#[pyo3(signature = (contexts, weights, n_components, max_iter = None, hidden = None,
    learning_rate = None, batch_size = None, seed = 0, reg_covar = 1e-6, gating_l2 = 1e-3,
    covariance = true, promp = None))]
#[allow(clippy::too_many_arguments)]
pub fn fit_eim<'py>(
    py: Python<'py>,
    contexts: PyReadonlyArrayDyn<'py, f64>,
    weights: PyReadonlyArrayDyn<'py, f64>,
    n_components: usize,
    max_iter: Option<usize>,
    hidden: Option<Vec<usize>>,
    learning_rate: Option<f64>,
    batch_size: Option<usize>,
    seed: u64,
    reg_covar: f64,
    gating_l2: f64,
    covariance: bool,
    promp: Option<PyRef<'py, ProMpHandle>>,
) -> PyResult<(Model, String)> {
    let set = sample_set(&contexts, &weights)?;
    let defaults = EimParams::new(n_components);
    let net = NetParams {
        hidden: hidden.unwrap_or(defaults.net.hidden.clone()),
        learning_rate: learning_rate.unwrap_or(defaults.net.learning_rate),
        batch_size: batch_size.unwrap_or(defaults.net.batch_size),
        seed,
        ..defaults.net.clone()
    };
    let params = EimParams {
        iterations: max_iter.unwrap_or(defaults.iterations),
        net,
        reg_covar,
        gating_l2,
        ..defaults
    }
    .check()
    .map_err(err)?;
    let f = py.detach(|| eim::fit(&set, &params)).map_err(err)?;
    let mut model = if covariance { f.model } else { f.model.without_covariance() };
    if let Some(p) = promp {
        model.promp = Some(p.settings.clone());
    }
    let report = serde_json::json!({ "trace": f.trace, "seconds": f.seconds });
    Ok((Model { inner: model }, json(&report)?))
}

/// Fits an MDN ("mdn") or a conditional flow ("flow") with the CLI's defaults. Returns
/// (model, its training report as JSON).
#[pyfunction]
#[pyo3(signature = (method, contexts, weights, n_components = 2, couplings = None,
    hidden = None, learning_rate = None, weight_decay = None, epochs = None, batch_size = None,
    validation = None, patience = None, seed = 0, promp = None))]
#[allow(clippy::too_many_arguments)]
pub fn fit_network<'py>(
    py: Python<'py>,
    method: &str,
    contexts: PyReadonlyArrayDyn<'py, f64>,
    weights: PyReadonlyArrayDyn<'py, f64>,
    n_components: usize,
    couplings: Option<usize>,
    hidden: Option<Vec<usize>>,
    learning_rate: Option<f64>,
    weight_decay: Option<f64>,
    epochs: Option<usize>,
    batch_size: Option<usize>,
    validation: Option<f64>,
    patience: Option<usize>,
    seed: u64,
    promp: Option<PyRef<'py, ProMpHandle>>,
) -> PyResult<(NetworkModel, String)> {
    let set = sample_set(&contexts, &weights)?;
    let net = |d: NetParams| {
        net_params(
            d,
            hidden.clone(),
            learning_rate,
            weight_decay,
            epochs,
            batch_size,
            validation,
            patience,
            seed,
        )
    };
    let (mut model, report) = match method {
        "mdn" => {
            let p =
                MdnParams { n_components, net: net(NetParams::default()) }.check().map_err(err)?;
            let f = py.detach(|| mdn::fit(&set, &p)).map_err(err)?;
            (HostModel::Mdn(f.model), f.report)
        }
        "flow" => {
            let d = FlowParams::default();
            let p = FlowParams { couplings: couplings.unwrap_or(d.couplings), net: net(d.net) }
                .check()
                .map_err(err)?;
            let f = py.detach(|| flow::fit(&set, &p)).map_err(err)?;
            (HostModel::Flow(f.model), f.report)
        }
        _ => return Err(value_error(format!("method '{method}': give 'mdn' or 'flow'"))),
    };
    if let Some(p) = promp {
        model.domain_mut().promp = Some(p.settings.clone());
    }
    Ok((NetworkModel { inner: model }, json(&report)?))
}

/// Whether `bytes` are a host model's file (safetensors) rather than a model file.
#[pyfunction]
pub fn is_host_model(bytes: &[u8]) -> bool {
    crate::nn::is_host_model(bytes)
}

/// A host model: an MDN or a conditional flow, as its safetensors file holds it.
#[derive(Debug)]
#[pyclass(module = "mlcur._native", frozen)]
pub struct NetworkModel {
    inner: HostModel,
}

#[pymethods]
impl NetworkModel {
    /// Reads a host-model file.
    #[staticmethod]
    fn load(path: std::path::PathBuf) -> PyResult<NetworkModel> {
        Ok(NetworkModel { inner: HostModel::load(&path).map_err(err)? })
    }

    /// Decodes host-model file bytes.
    #[staticmethod]
    fn from_bytes(bytes: &[u8]) -> PyResult<NetworkModel> {
        HostModel::from_bytes(bytes)
            .map(|inner| NetworkModel { inner })
            .map_err(|e| value_error(format!("host model bytes: {e}")))
    }

    /// Pickling: the host-model file, which holds the whole model.
    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
    ) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, pyo3::types::PyBytes>,))> {
        let bytes = slf.get().inner.to_bytes().map_err(err)?;
        pickled(slf.as_any(), &bytes)
    }

    /// The file's bytes (the same model always gives the same bytes).
    fn to_bytes(&self) -> PyResult<Vec<u8>> {
        self.inner.to_bytes().map_err(err)
    }

    /// Writes the file atomically (a temporary file beside it, then renamed).
    fn save(&self, path: std::path::PathBuf) -> PyResult<()> {
        crate::output::check_target(&path).map_err(err)?;
        self.inner.save(&path).map_err(err)
    }

    /// (weights N x W, component N, gating N x K) for contexts N x C; the flow has one
    /// "component".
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
        let p = py.detach(|| self.inner.predict_all(&c, choice)).map_err(err)?;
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
        let promp = self.inner.domain().promp.as_ref();
        let t = py
            .detach(|| {
                let p = self.inner.predict_all(&c, choice)?;
                play_predictions(promp, p, steps, duration)
            })
            .map_err(err)?;
        Ok(trajectory_arrays(py, t))
    }

    /// ln p(w|c) of every row.
    fn log_likelihood<'py>(
        &self,
        py: Python<'py>,
        contexts: PyReadonlyArrayDyn<'py, f64>,
        weights: PyReadonlyArrayDyn<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let set = sample_set(&contexts, &weights)?;
        let ll = py.detach(|| self.inner.log_likelihoods(&set)).map_err(err)?;
        Ok(Array1::from_vec(ll).into_pyarray(py))
    }

    /// The mean ln p(w|c) of the rows, summed in order as `mlcur-train eval` does.
    fn score(
        &self,
        py: Python<'_>,
        contexts: PyReadonlyArrayDyn<'_, f64>,
        weights: PyReadonlyArrayDyn<'_, f64>,
    ) -> PyResult<f64> {
        let set = sample_set(&contexts, &weights)?;
        let ll = py.detach(|| self.inner.log_likelihoods(&set)).map_err(err)?;
        Ok(crate::scores::mean(&ll))
    }

    /// "mdn" or "flow".
    #[getter]
    fn kind(&self) -> &'static str {
        self.inner.kind()
    }

    /// Components K of an MDN; 1 for a flow.
    #[getter]
    fn n_components(&self) -> usize {
        match &self.inner {
            HostModel::Mdn(m) => m.n_components,
            HostModel::Flow(_) => 1,
        }
    }

    /// Context dimension C.
    #[getter]
    fn context_dim(&self) -> usize {
        self.inner.domain().context_dim
    }

    /// Output dimension W.
    #[getter]
    fn output_dim(&self) -> usize {
        self.inner.domain().output_dim
    }

    /// Weights and biases of the networks.
    #[getter]
    fn n_parameters(&self) -> usize {
        self.inner.parameters()
    }

    /// The ProMP as a dict (joints, centres, width, duration), or None for a vector model.
    #[getter]
    fn promp<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, pyo3::types::PyDict>>> {
        super::promp_dict(py, self.inner.domain().promp.as_ref())
    }
}
