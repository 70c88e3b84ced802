//! The host-model file: a safetensors file (readable by any safetensors library) whose
//! metadata holds one key, `mlcur`, a JSON header:
//!
//! ```text
//! { "format": "mlcur-host-model", "version": 1, "kind": "mdn" | "flow",
//!   "context_dim": C, "output_dim": W, "hidden": [..], "components": K or couplings,
//!   "context_mean": [C], "context_scale": [C], "sample_mean": [W], "sample_scale": [W],
//!   "context_bounds": [[lo, hi], ..], "promp": null | {joints, centres, width, duration},
//!   "crc32": CRC-32/ISO-HDLC (below) }
//! ```
//!
//! and one F64 tensor per layer: `net.{l}.weight` (in x out) and `net.{l}.bias` (out) for an
//! MDN, `coupling.{i}.{l}.weight` / `.bias` for a flow. The checksum covers the header's
//! values and every tensor: it is the CRC of the header as written with `crc32` set to 0
//! (serde_json's compact form, fields in the order above), then every tensor's little-endian
//! bytes in name order. The decoder refuses anything else:
//! a missing, extra or misshapen tensor, a value that is not finite, a header out of range, a
//! wrong checksum.

use std::collections::HashMap;
use std::path::Path;

use safetensors::{Dtype, SafeTensors, tensor::TensorView};
use serde::{Deserialize, Serialize};

use super::domain::Domain;
use super::flow::Flow;
use super::mdn::Mdn;
use super::net::{Mlp, NnResult, Standardiser};
use super::params::{MAX_COUPLINGS, MAX_LAYERS, MAX_WIDTH};
use crate::error::TrainError;
use crate::model::ProMpSettings;
use crate::params::MAX_COMPONENTS;
use crate::predict::{Choice, Predictions};

/// The `format` every host-model header names.
pub const FORMAT: &str = "mlcur-host-model";
/// The version this build writes and reads.
pub const VERSION: u32 = 1;
/// The widest context and output a host model may have.
pub const MAX_DIM: usize = 1 << 16;

/// A model that runs on the host only: a network the firmware's fixed-size core cannot hold.
#[derive(Debug)]
pub enum HostModel {
    /// A mixture density network.
    Mdn(Mdn),
    /// A conditional normalising flow.
    Flow(Flow),
}

/// Why a host-model file was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum HostFileError {
    /// Not a safetensors file, or a malformed one.
    #[error("not a safetensors file: {0}")]
    Container(String),
    /// The metadata has no `mlcur` header, or it is not the header's JSON.
    #[error("no mlcur host-model header: {0}")]
    Header(String),
    /// A version this build cannot read.
    #[error(
        "host-model version {found}; this build reads version {VERSION} (a newer mlcur wrote it)"
    )]
    Version {
        /// The file's version.
        found: u32,
    },
    /// A header value out of its range.
    #[error("header: {0}")]
    Value(String),
    /// A tensor missing, extra, of the wrong type or shape, or with a value that is not finite.
    #[error("tensor {name}: {problem}")]
    Tensor {
        /// Its name.
        name: String,
        /// What is wrong.
        problem: String,
    },
    /// The tensors' bytes do not match the header's checksum.
    #[error(
        "checksum mismatch: the header says {stored:#010x}, the tensors give {computed:#010x} (the file is damaged)"
    )]
    Checksum {
        /// In the header.
        stored: u32,
        /// Of the bytes.
        computed: u32,
    },
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct PrompHeader {
    joints: usize,
    centres: Vec<f64>,
    width: f64,
    duration: Option<f64>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Header {
    format: String,
    version: u32,
    kind: String,
    context_dim: usize,
    output_dim: usize,
    hidden: Vec<usize>,
    components: usize,
    context_mean: Vec<f64>,
    context_scale: Vec<f64>,
    sample_mean: Vec<f64>,
    sample_scale: Vec<f64>,
    context_bounds: Vec<[f64; 2]>,
    promp: Option<PrompHeader>,
    crc32: u32,
}

/// The file's checksum: the header's canonical JSON with `crc32` at 0, then the tensors.
fn checksum(h: &Header, tensors: &[u8]) -> Result<u32, serde_json::Error> {
    let mut canonical = serde_json::to_vec(&Header { crc32: 0, ..h.clone() })?;
    canonical.extend_from_slice(tensors);
    Ok(mlcur_core::format::checksum(&canonical))
}

fn value(m: impl Into<String>) -> HostFileError {
    HostFileError::Value(m.into())
}

fn le_bytes(v: &[f64]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// The tensors of one network under `prefix`, and their layer sizes.
fn net_tensors(
    prefix: &str,
    net: &Mlp,
    out: &mut Vec<(String, Vec<usize>, Vec<u8>)>,
) -> NnResult<()> {
    for (l, (w, b)) in net.values()?.into_iter().enumerate() {
        let (i, o) = (w.len() / b.len().max(1), b.len());
        out.push((format!("{prefix}.{l}.weight"), vec![i, o], le_bytes(&w)));
        out.push((format!("{prefix}.{l}.bias"), vec![o], le_bytes(&b)));
    }
    Ok(())
}

impl HostModel {
    /// What it maps from and to.
    pub fn domain(&self) -> &Domain {
        match self {
            HostModel::Mdn(m) => &m.domain,
            HostModel::Flow(f) => &f.domain,
        }
    }

    /// The ProMP settings, writable so the CLI can attach the projection's.
    pub fn domain_mut(&mut self) -> &mut Domain {
        match self {
            HostModel::Mdn(m) => &mut m.domain,
            HostModel::Flow(f) => &mut f.domain,
        }
    }

    /// ln p(w_i|c_i) of every sample of `data`, in its own units.
    ///
    /// # Errors
    ///
    /// [`TrainError::Shape`] for data of the wrong shape.
    pub fn log_likelihoods(&self, data: &crate::SampleSet) -> Result<Vec<f64>, TrainError> {
        match self {
            HostModel::Mdn(m) => m.log_likelihoods(data),
            HostModel::Flow(f) => f.log_likelihoods(data),
        }
    }

    /// Weights and biases of the networks.
    pub fn parameters(&self) -> usize {
        let count =
            |n: &Mlp| n.layers.iter().map(|l| l.w.elem_count() + l.b.elem_count()).sum::<usize>();
        match self {
            HostModel::Mdn(m) => count(&m.net),
            HostModel::Flow(f) => f.couplings.iter().map(count).sum(),
        }
    }

    /// "mdn" or "flow".
    pub fn kind(&self) -> &'static str {
        match self {
            HostModel::Mdn(_) => "mdn",
            HostModel::Flow(_) => "flow",
        }
    }

    /// Predictions for every row of `contexts` (see [`Mdn::predict_all`], [`Flow::predict_all`]).
    ///
    /// # Errors
    ///
    /// [`TrainError::Shape`] for contexts of the wrong width or with a non-finite value;
    /// [`TrainError::Infeasible`] for a rule the model cannot follow.
    pub fn predict_all(
        &self,
        contexts: &faer::Mat<f64>,
        choice: Choice,
    ) -> Result<Predictions, TrainError> {
        match self {
            HostModel::Mdn(m) => m.predict_all(contexts, choice),
            HostModel::Flow(f) => f.predict_all(contexts, choice),
        }
    }

    /// The file's bytes: the same model always gives the same bytes.
    ///
    /// # Errors
    ///
    /// [`TrainError::Infeasible`] if the network cannot be read out (it never happens for a
    /// trained model).
    pub fn to_bytes(&self) -> Result<Vec<u8>, TrainError> {
        let mut tensors = Vec::new();
        let (hidden, components) = match self {
            HostModel::Mdn(m) => {
                net_tensors("net", &m.net, &mut tensors)?;
                (m.hidden.clone(), m.n_components)
            }
            HostModel::Flow(f) => {
                for (i, c) in f.couplings.iter().enumerate() {
                    net_tensors(&format!("coupling.{i}"), c, &mut tensors)?;
                }
                (f.hidden.clone(), f.couplings.len())
            }
        };
        tensors.sort_by(|a, b| a.0.cmp(&b.0));
        let mut crc = Vec::new();
        for t in &tensors {
            crc.extend_from_slice(&t.2);
        }
        let d = self.domain();
        let header = Header {
            format: FORMAT.into(),
            version: VERSION,
            kind: self.kind().into(),
            context_dim: d.context_dim,
            output_dim: d.output_dim,
            hidden,
            components,
            context_mean: d.contexts.mean.clone(),
            context_scale: d.contexts.scale.clone(),
            sample_mean: d.samples.mean.clone(),
            sample_scale: d.samples.scale.clone(),
            context_bounds: d.context_bounds.iter().map(|&(a, b)| [a, b]).collect(),
            promp: d.promp.as_ref().map(|p| PrompHeader {
                joints: p.joints,
                centres: p.centres.clone(),
                width: p.width,
                duration: p.duration,
            }),
            crc32: 0,
        };
        let mut header = header;
        header.crc32 = checksum(&header, &crc)
            .map_err(|e| TrainError::Infeasible(format!("host-model header: {e}")))?;
        let json = serde_json::to_string(&header)
            .map_err(|e| TrainError::Infeasible(format!("host-model header: {e}")))?;
        let views = tensors
            .iter()
            .map(|(name, shape, bytes)| {
                TensorView::new(Dtype::F64, shape.clone(), bytes).map(|v| (name.clone(), v))
            })
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| TrainError::Infeasible(format!("host-model tensors: {e}")))?;
        // One metadata key, so the header's bytes do not depend on a hash map's order.
        let meta = HashMap::from([("mlcur".to_string(), json)]);
        safetensors::serialize(views, Some(meta))
            .map_err(|e| TrainError::Infeasible(format!("host-model file: {e}")))
    }

    /// Reads a host model from its bytes, checking everything (see the module docs).
    ///
    /// # Errors
    ///
    /// [`HostFileError`] naming the first problem.
    pub fn from_bytes(bytes: &[u8]) -> Result<HostModel, HostFileError> {
        let st =
            SafeTensors::deserialize(bytes).map_err(|e| HostFileError::Container(e.to_string()))?;
        let (_, meta) = SafeTensors::read_metadata(bytes)
            .map_err(|e| HostFileError::Container(e.to_string()))?;
        let json = meta
            .metadata()
            .as_ref()
            .and_then(|m| m.get("mlcur"))
            .ok_or_else(|| HostFileError::Header("the metadata has no `mlcur` key".into()))?;
        #[derive(Deserialize)]
        struct Probe {
            format: String,
            version: u32,
        }
        let probe: Probe =
            serde_json::from_str(json).map_err(|e| HostFileError::Header(e.to_string()))?;
        if probe.format != FORMAT {
            return Err(HostFileError::Header(format!(
                "format {:?}, expected {FORMAT:?}",
                probe.format
            )));
        }
        if probe.version != VERSION {
            return Err(HostFileError::Version { found: probe.version });
        }
        let h: Header =
            serde_json::from_str(json).map_err(|e| HostFileError::Header(e.to_string()))?;
        let domain = check_header(&h)?;
        let (c, w) = (h.context_dim, h.output_dim);
        // Every tensor the header implies, in the order the networks need them.
        let mut expected: Vec<(String, Vec<usize>)> = Vec::new();
        let nets: Vec<(String, Vec<usize>)> = match h.kind.as_str() {
            "mdn" => {
                vec![("net".into(), super::net::sizes(c, &h.hidden, h.components * (1 + 2 * w)))]
            }
            "flow" => (0..h.components)
                .map(|i| {
                    (
                        format!("coupling.{i}"),
                        super::net::sizes(w + c, &h.hidden, super::flow::conditioner_outputs(w)),
                    )
                })
                .collect(),
            k => return Err(value(format!("kind {k:?}: expected \"mdn\" or \"flow\""))),
        };
        for (prefix, sizes) in &nets {
            for (l, pair) in sizes.windows(2).enumerate() {
                expected.push((format!("{prefix}.{l}.weight"), vec![pair[0], pair[1]]));
                expected.push((format!("{prefix}.{l}.bias"), vec![pair[1]]));
            }
        }
        let present = st.names();
        if let Some(extra) = present.iter().find(|n| !expected.iter().any(|(e, _)| e == *n)) {
            return Err(HostFileError::Tensor {
                name: (*extra).to_string(),
                problem: format!("not part of a {} model", h.kind),
            });
        }
        let mut values: HashMap<String, Vec<f64>> = HashMap::new();
        for (name, shape) in &expected {
            let t = st.tensor(name).map_err(|_| HostFileError::Tensor {
                name: name.clone(),
                problem: "missing".into(),
            })?;
            let bad = |problem: String| HostFileError::Tensor { name: name.clone(), problem };
            if t.dtype() != Dtype::F64 {
                return Err(bad(format!("{:?}, expected F64", t.dtype())));
            }
            if t.shape() != shape.as_slice() {
                return Err(bad(format!("shape {:?}, expected {shape:?}", t.shape())));
            }
            let v: Vec<f64> = t
                .data()
                .chunks_exact(8)
                .map(|b| f64::from_le_bytes(b.try_into().unwrap_or([0; 8])))
                .collect();
            if let Some(k) = v.iter().position(|x| !x.is_finite()) {
                return Err(bad(format!("value {k} is {} (must be finite)", v[k])));
            }
            values.insert(name.clone(), v);
        }
        let mut names: Vec<&String> = values.keys().collect();
        names.sort();
        let mut bytes_in_order = Vec::new();
        for n in names {
            bytes_in_order.extend(le_bytes(&values[n]));
        }
        let computed =
            checksum(&h, &bytes_in_order).map_err(|e| HostFileError::Header(e.to_string()))?;
        if computed != h.crc32 {
            return Err(HostFileError::Checksum { stored: h.crc32, computed });
        }
        let build = |prefix: &str, sizes: &[usize]| -> Result<Mlp, HostFileError> {
            let layers: Vec<(Vec<f64>, Vec<f64>)> = (0..sizes.len() - 1)
                .map(|l| {
                    (
                        values[&format!("{prefix}.{l}.weight")].clone(),
                        values[&format!("{prefix}.{l}.bias")].clone(),
                    )
                })
                .collect();
            Mlp::from_values(&layers, sizes).map_err(|e| value(e.to_string()))
        };
        Ok(match h.kind.as_str() {
            "mdn" => HostModel::Mdn(Mdn {
                domain,
                n_components: h.components,
                hidden: h.hidden.clone(),
                net: build(&nets[0].0, &nets[0].1)?,
            }),
            _ => HostModel::Flow(Flow {
                domain,
                hidden: h.hidden.clone(),
                couplings: nets.iter().map(|(p, s)| build(p, s)).collect::<Result<Vec<_>, _>>()?,
            }),
        })
    }

    /// Writes the model to `path` atomically (all or nothing).
    ///
    /// # Errors
    ///
    /// [`TrainError::Io`] when the file cannot be written.
    pub fn save(&self, path: &Path) -> Result<(), TrainError> {
        crate::output::write_atomically(path, &self.to_bytes()?)
    }

    /// Reads a host model from `path`.
    ///
    /// # Errors
    ///
    /// [`TrainError::Io`] when the file cannot be read, [`TrainError::HostModel`] when the
    /// decoder refuses it.
    pub fn load(path: &Path) -> Result<HostModel, TrainError> {
        let bytes =
            std::fs::read(path).map_err(|source| TrainError::Io { path: path.into(), source })?;
        HostModel::from_bytes(&bytes)
            .map_err(|reason| TrainError::HostModel { path: path.into(), reason })
    }
}

/// Whether `bytes` look like a safetensors file (an 8-byte header length, then JSON).
pub fn is_host_model(bytes: &[u8]) -> bool {
    bytes.len() > 8 && bytes[8] == b'{'
}

fn check_header(h: &Header) -> Result<Domain, HostFileError> {
    let (c, w) = (h.context_dim, h.output_dim);
    if !(1..=MAX_DIM).contains(&c) || !(1..=MAX_DIM).contains(&w) {
        return Err(value(format!("context {c} and output {w}: each must be 1 to {MAX_DIM}")));
    }
    if h.hidden.is_empty()
        || h.hidden.len() > MAX_LAYERS
        || h.hidden.iter().any(|&x| x == 0 || x > MAX_WIDTH)
    {
        return Err(value(format!(
            "hidden {:?}: 1 to {MAX_LAYERS} layers of 1 to {MAX_WIDTH}",
            h.hidden
        )));
    }
    let most = if h.kind == "flow" { MAX_COUPLINGS } else { MAX_COMPONENTS };
    let least = if h.kind == "flow" { 2 } else { 1 };
    if !(least..=most).contains(&h.components) {
        return Err(value(format!("{} components or couplings: {least} to {most}", h.components)));
    }
    let contexts = Standardiser { mean: h.context_mean.clone(), scale: h.context_scale.clone() };
    let samples = Standardiser { mean: h.sample_mean.clone(), scale: h.sample_scale.clone() };
    if !contexts.check(c) || !samples.check(w) {
        return Err(value(
            "the standardisation needs one finite mean and one positive scale per dimension",
        ));
    }
    if h.context_bounds.len() != c
        || h.context_bounds.iter().any(|[lo, hi]| !(lo.is_finite() && hi.is_finite() && lo <= hi))
    {
        return Err(value(
            "context_bounds: one finite [lo, hi] with lo <= hi per context dimension",
        ));
    }
    let promp = match &h.promp {
        None => None,
        Some(p) => {
            if p.joints == 0
                || p.centres.is_empty()
                || p.joints.checked_mul(p.centres.len()) != Some(w)
            {
                return Err(value(format!(
                    "promp: {} joints x {} basis functions must give the {w} outputs",
                    p.joints,
                    p.centres.len()
                )));
            }
            let s = ProMpSettings {
                joints: p.joints,
                centres: p.centres.clone(),
                width: p.width,
                duration: p.duration,
            };
            s.check(mlcur_core::ScalarType::F64).map_err(|e| value(format!("promp: {e}")))?;
            Some(s)
        }
    };
    Ok(Domain {
        context_dim: c,
        output_dim: w,
        contexts,
        samples,
        context_bounds: h.context_bounds.iter().map(|&[a, b]| (a, b)).collect(),
        promp,
    })
}

/// A model file of either kind: the firmware's mixture format or a host model.
#[derive(Debug)]
pub enum AnyModel {
    /// A mixture of linear experts (ML-Cur, EM, EIM): runs in the core too.
    Mixture(crate::MixtureModel),
    /// A network (MDN, flow): host only.
    Host(HostModel),
}

impl AnyModel {
    /// Reads either kind, telling them apart by their first bytes.
    ///
    /// # Errors
    ///
    /// [`TrainError::Io`] when the file cannot be read; the decoder's error when it refuses it.
    pub fn load(path: &Path) -> Result<AnyModel, TrainError> {
        let bytes =
            std::fs::read(path).map_err(|source| TrainError::Io { path: path.into(), source })?;
        if is_host_model(&bytes) {
            HostModel::from_bytes(&bytes)
                .map(AnyModel::Host)
                .map_err(|reason| TrainError::HostModel { path: path.into(), reason })
        } else {
            crate::MixtureModel::from_bytes(&bytes)
                .map(AnyModel::Mixture)
                .map_err(|reason| TrainError::Decode { path: path.into(), reason })
        }
    }

    /// Context and output dimensions, and the ProMP settings if any.
    pub fn shape(&self) -> (usize, usize, Option<&ProMpSettings>) {
        match self {
            AnyModel::Mixture(m) => (m.context_dim, m.output_dim, m.promp.as_ref()),
            AnyModel::Host(h) => {
                let d = h.domain();
                (d.context_dim, d.output_dim, d.promp.as_ref())
            }
        }
    }

    /// Predictions for every row of `contexts`.
    ///
    /// # Errors
    ///
    /// As [`crate::predict::predict_all`] and [`HostModel::predict_all`].
    pub fn predict_all(
        &self,
        contexts: &faer::Mat<f64>,
        choice: Choice,
    ) -> Result<Predictions, TrainError> {
        match self {
            AnyModel::Mixture(m) => crate::predict::predict_all(m, contexts, choice),
            AnyModel::Host(h) => h.predict_all(contexts, choice),
        }
    }
}
