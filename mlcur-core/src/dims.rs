//! The shape of a model: what it predicts, how it gates, and its dimensions. The vocabulary the
//! header, the errors and the model types share.

use core::fmt;

use crate::real::ScalarType;

/// What a model predicts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum ModelKind {
    /// The output vector is the prediction (e.g. joint angles of the planar reacher).
    Vector,
    /// The output vector holds ProMP weights; the file carries the basis settings.
    ProMp,
}

impl ModelKind {
    #[cfg(feature = "host")]
    pub(crate) const fn tag(self) -> u8 {
        match self {
            ModelKind::Vector => 0,
            ModelKind::ProMp => 1,
        }
    }

    pub(crate) const fn from_tag(tag: u8) -> Option<Self> {
        match tag {
            0 => Some(ModelKind::Vector),
            1 => Some(ModelKind::ProMp),
            _ => None,
        }
    }
}

impl fmt::Display for ModelKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            ModelKind::Vector => "vector",
            ModelKind::ProMp => "ProMP",
        })
    }
}

/// How a model computes its gating p(o|c).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum Gating {
    /// ML-Cur's: a Gaussian context distribution p(c|o) per component and a prior p(o), inverted
    /// by Bayes' rule.
    Context,
    /// The standard mixture of experts' (EM baseline): p(o|c) = softmax_o(g_o^T [c; 1]).
    Softmax,
}

impl Gating {
    #[cfg(feature = "host")]
    pub(crate) const fn tag(self) -> u8 {
        match self {
            Gating::Context => 0,
            Gating::Softmax => 1,
        }
    }

    pub(crate) const fn from_tag(tag: u8) -> Option<Self> {
        match tag {
            0 => Some(Gating::Context),
            1 => Some(Gating::Softmax),
            _ => None,
        }
    }
}

impl fmt::Display for Gating {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Gating::Context => "context-Gaussian",
            Gating::Softmax => "softmax",
        })
    }
}

/// A dimension of a model, named in errors.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum Dimension {
    /// K, the number of components.
    Components,
    /// C, the context dimension.
    Context,
    /// W, the output dimension (D * B for ProMP models).
    Output,
    /// S, the side of the stored expert covariance factor (0 or W).
    Covariance,
    /// D, the number of joints (ProMP models; 0 otherwise).
    Joints,
    /// B, basis functions per joint (ProMP models; 0 otherwise).
    Basis,
}

impl fmt::Display for Dimension {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Dimension::Components => "components K",
            Dimension::Context => "context dimension C",
            Dimension::Output => "output dimension W",
            Dimension::Covariance => "covariance side S",
            Dimension::Joints => "joints D",
            Dimension::Basis => "basis functions B",
        })
    }
}

/// Every dimension of a model.
///
/// ```
/// use mlcur_core::{Gating, ModelKind, ProMpModel};
///
/// // The dimensions a model type decodes, as the file header states them.
/// let dims = ProMpModel::<f32, 12, 4, 5, 7, 20, 140, 0>::dims();
/// assert_eq!((dims.kind, dims.gating), (ModelKind::ProMp, Gating::Context));
/// assert_eq!((dims.components, dims.output, dims.covariance), (12, 140, 0));
/// assert!(dims.is_valid());
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Dims {
    /// Vector or ProMP model.
    pub kind: ModelKind,
    /// How the gating is computed.
    pub gating: Gating,
    /// K.
    pub components: usize,
    /// C.
    pub context: usize,
    /// W.
    pub output: usize,
    /// S: 0 or W.
    pub covariance: usize,
    /// D (0 for vector models).
    pub joints: usize,
    /// B (0 for vector models).
    pub basis: usize,
    /// Whether each component stores 1/2 ln |S_o| ([`crate::Field::ExpertLogDet`]), which the
    /// highest-peak rule needs. Only without covariance (S = 0): with S = W it follows from the
    /// stored factor.
    pub expert_log_det: bool,
}

impl Dims {
    /// Whether these dimensions describe a model this format can hold.
    pub fn is_valid(&self) -> bool {
        let shape = match self.kind {
            ModelKind::Vector => self.joints == 0 && self.basis == 0,
            ModelKind::ProMp => {
                self.joints > 0
                    && self.basis > 0
                    && self.joints.checked_mul(self.basis) == Some(self.output)
            }
        };
        shape
            && self.components > 0
            && self.output > 0
            && (self.covariance == 0 || self.covariance == self.output)
            && !(self.expert_log_det && self.covariance > 0)
            && u32::try_from(self.components).is_ok()
            && u32::try_from(self.context).is_ok()
            && u32::try_from(self.output).is_ok()
    }

    /// Number of scalars in the payload (without the duration), or `None` on overflow.
    pub fn scalar_count(&self) -> Option<usize> {
        let k = self.components;
        let c = self.context;
        let tri = |n: usize| n.checked_mul(n.checked_add(1)?).map(|x| x / 2);
        let gating = match self.gating {
            Gating::Context => c.checked_add(tri(c)?)?,
            Gating::Softmax => c.checked_add(1)?,
        };
        let per_component = gating
            .checked_add(c.checked_add(1)?.checked_mul(self.output)?)?
            .checked_add(tri(self.covariance)?)?
            .checked_add(usize::from(self.expert_log_det))?;
        let prior = if self.gating == Gating::Context { k } else { 0 };
        let promp = match self.kind {
            ModelKind::Vector => 0,
            ModelKind::ProMp => self.basis.checked_add(1)?,
        };
        prior
            .checked_add(c.checked_mul(2)?)?
            .checked_add(k.checked_mul(per_component)?)?
            .checked_add(promp)
    }

    /// Payload length in bytes for scalars of `scalar` type, or `None` on overflow.
    pub fn payload_len(&self, scalar: ScalarType, has_duration: bool) -> Option<usize> {
        let mut n = self.scalar_count()?.checked_mul(scalar.size())?;
        if self.kind == ModelKind::ProMp {
            // postcard Option: one tag byte, then the value if present.
            n = n.checked_add(1 + if has_duration { scalar.size() } else { 0 })?;
        }
        Some(n)
    }
}
