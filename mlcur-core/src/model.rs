//! Decodable models: a plain vector [`Mixture`] and a [`ProMpModel`] (mixture over ProMP weights
//! plus the ProMP settings), with their link to the file format.

use nalgebra::SMatrix;

use crate::clearance::Clearance;
use crate::decode::decode_checked;
use crate::dims::{Dims, Gating, ModelKind};
use crate::error::{DecodeError, Field, InputError};
use crate::format::Slot;
use crate::inference;
use crate::limits::JointLimits;
use crate::mixture::{Mixture, Rule};
use crate::promp::ProMp;
use crate::real::Real;
use crate::state::State;

fn set<T: Real, const R: usize, const C: usize>(
    m: &mut SMatrix<T, R, C>,
    r: usize,
    c: usize,
    v: T,
) {
    if let Some(x) = m.get_mut((r, c)) {
        *x = v;
    }
}

impl<T: Real, const K: usize, const C: usize, const C1: usize, const W: usize, const S: usize>
    Mixture<T, K, C, C1, W, S>
{
    /// Dimensions of this model type, as a vector model.
    pub const fn dims() -> Dims {
        Dims {
            kind: ModelKind::Vector,
            gating: Gating::Context,
            components: K,
            context: C,
            output: W,
            covariance: S,
            joints: 0,
            basis: 0,
            expert_log_det: false,
        }
    }

    /// Decodes a vector model file into `self`, in place. Every check runs before anything is
    /// stored: on error `self` is unchanged.
    ///
    /// ```
    /// use mlcur_core::{Mixture, DecodeError};
    /// let mut model = Mixture::<f32, 2, 1, 2, 3, 0>::zeroed();
    /// assert_eq!(model.decode_into(b"not a model"), Err(DecodeError::BadMagic));
    /// ```
    ///
    /// # Errors
    ///
    /// [`DecodeError`] for any fault of the file (header, length, CRC-32, values), or
    /// [`DecodeError::KindMismatch`], [`DecodeError::DimensionMismatch`] or
    /// [`DecodeError::ScalarMismatch`] when it is not a file of this type; `self` is then
    /// unchanged.
    pub fn decode_into(&mut self, bytes: &[u8]) -> Result<(), DecodeError> {
        let () = Self::SHAPE;
        // The closure only runs once every check has passed.
        let mut started = false;
        let header = decode_checked::<T>(bytes, Some(&Self::dims()), |slot, v| {
            if !started {
                started = true;
                self.clear_factors();
            }
            self.store(slot, v);
        })?;
        self.derive(&header.dims);
        Ok(())
    }

    /// Zeroes the Cholesky factors, whose upper triangles the file does not hold.
    fn clear_factors(&mut self) {
        for m in self.context_precision.iter_mut() {
            m.fill(T::ZERO);
        }
        for m in self.expert_covariance.iter_mut() {
            m.fill(T::ZERO);
        }
    }

    /// Stores one decoded value (indices come from a layout checked against K, C, W, S).
    pub(crate) fn store(&mut self, slot: &Slot, v: T) {
        let Slot { field, component: o, row, col, .. } = *slot;
        match field {
            Field::Prior => {
                if let Some(x) = self.prior.get_mut(o) {
                    *x = v;
                }
            }
            Field::ContextBounds => {
                let bounds =
                    if col == 0 { &mut self.context_lower } else { &mut self.context_upper };
                if let Some(x) = bounds.get_mut(row) {
                    *x = v;
                }
            }
            Field::ContextMean => {
                if let Some(x) = self.context_mean.get_mut(o).and_then(|m| m.get_mut(row)) {
                    *x = v;
                }
            }
            Field::ContextPrecision => {
                if let Some(m) = self.context_precision.get_mut(o) {
                    set(m, row, col, v);
                }
            }
            Field::ExpertMean => {
                if let Some(m) = self.expert.get_mut(o) {
                    set(m, row, col, v);
                }
            }
            Field::ExpertCovariance => {
                if let Some(m) = self.expert_covariance.get_mut(o) {
                    set(m, row, col, v);
                }
            }
            Field::GatingWeights => {
                if let Some(x) = self.gating_weights.get_mut(o).and_then(|g| g.get_mut(row)) {
                    *x = v;
                }
            }
            Field::ExpertLogDet => {
                if let Some(x) = self.expert_half_log_det.get_mut(o) {
                    *x = v;
                }
            }
            Field::BasisWidth | Field::BasisCentres | Field::Duration => {}
        }
    }

    /// Computes what evaluation needs from the stored values: ln p(o), the log-normalisers and,
    /// from a stored factor, 1/2 ln |S_o|.
    fn derive(&mut self, dims: &Dims) {
        self.softmax = dims.gating == Gating::Softmax;
        self.has_log_det = S > 0 || dims.expert_log_det;
        for o in 0..K {
            let mut largest = T::ZERO;
            for &a in self.expert[o].as_slice() {
                largest = if a.abs() > largest { a.abs() } else { largest };
            }
            self.expert_bound[o] = T::from_usize(2 * (C + 1)) * largest;
            if S > 0 {
                let mut half_log_det = T::ZERO;
                for i in 0..S {
                    half_log_det += self.expert_covariance[o][(i, i)].ln();
                }
                self.expert_half_log_det[o] = half_log_det;
            } else if !dims.expert_log_det {
                self.expert_half_log_det[o] = T::ZERO;
            }
            if self.softmax {
                // Not used by softmax gating; keep them inert.
                self.log_prior[o] = T::ZERO;
                self.context_log_norm[o] = T::ZERO;
                continue;
            }
            self.log_prior[o] = self.prior[o].ln();
            self.context_log_norm[o] =
                inference::context_log_norm(self.context_precision[o].as_slice(), C);
        }
    }
}

/// A mixture of `K` linear experts over ProMP weights: contexts of dimension `C` (`C1 = C + 1`),
/// `D` joints with `B` basis functions each (`W = D * B` weights), expert covariance side `S`
/// (0 or W). For example the Franka Panda obstacle task on firmware:
/// `ProMpModel<f32, 12, 4, 5, 7, 20, 140, 0>`.
///
/// ```
/// use mlcur_core::{ProMpModel, Rule};
///
/// let file = include_bytes!("../../models/golden-promp-f32.mlcur");
/// // 3 components, 2-D context (C1 = 3), 2 joints x 4 basis functions (W = 8), no covariance.
/// let mut model = ProMpModel::<f32, 3, 2, 3, 2, 4, 8, 0>::zeroed();
/// model.decode_into(file)?;
/// let mut weights = [0.0f32; 8];
/// let component = model.weights(&[0.5, -0.5], &mut weights)?;
/// let (mut q, mut qd) = ([[0.0f32; 2]; 50], [[0.0f32; 2]; 50]);
/// assert_eq!(model.trajectory(&[0.5, -0.5], None, &mut q, &mut qd)?, component);
/// # Ok::<(), Box<dyn core::error::Error>>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct ProMpModel<
    T,
    const K: usize,
    const C: usize,
    const C1: usize,
    const D: usize,
    const B: usize,
    const W: usize,
    const S: usize,
> {
    pub(crate) mixture: Mixture<T, K, C, C1, W, S>,
    pub(crate) promp: ProMp<T, D, B, W>,
}

impl<
    T: Real,
    const K: usize,
    const C: usize,
    const C1: usize,
    const D: usize,
    const B: usize,
    const W: usize,
    const S: usize,
> ProMpModel<T, K, C, C1, D, B, W, S>
{
    /// All-zero placeholder for a `static`, before [`ProMpModel::decode_into`]. Inert: uniform
    /// gating, zero weights, and no duration.
    pub const fn zeroed() -> Self {
        let () = ProMp::<T, D, B, W>::SHAPE;
        ProMpModel { mixture: Mixture::zeroed(), promp: ProMp::zeroed() }
    }

    /// Dimensions of this model type.
    pub const fn dims() -> Dims {
        Dims {
            kind: ModelKind::ProMp,
            gating: Gating::Context,
            components: K,
            context: C,
            output: W,
            covariance: S,
            joints: D,
            basis: B,
            expert_log_det: false,
        }
    }

    /// Decodes a ProMP model file into `self`, in place; on error `self` is unchanged.
    ///
    /// # Errors
    ///
    /// [`DecodeError`] for any fault of the file (header, length, CRC-32, values), or
    /// [`DecodeError::KindMismatch`], [`DecodeError::DimensionMismatch`] or
    /// [`DecodeError::ScalarMismatch`] when it is not a file of this type; `self` is then
    /// unchanged.
    pub fn decode_into(&mut self, bytes: &[u8]) -> Result<(), DecodeError> {
        let () = ProMp::<T, D, B, W>::SHAPE;
        let () = Mixture::<T, K, C, C1, W, S>::SHAPE;
        // Check first (the closure below only runs after every check passed).
        let mut started = false;
        let mixture = &mut self.mixture;
        let promp = &mut self.promp;
        let header = decode_checked::<T>(bytes, Some(&Self::dims()), |slot, v| {
            if !started {
                started = true;
                mixture.clear_factors();
                promp.duration = T::ZERO;
            }
            match slot.field {
                Field::BasisWidth => promp.basis.width = v,
                Field::BasisCentres => {
                    if let Some(c) = promp.basis.centres.get_mut(slot.row) {
                        *c = v;
                    }
                }
                Field::Duration => promp.duration = v,
                _ => mixture.store(slot, v),
            }
        })?;
        mixture.derive(&header.dims);
        promp.basis.derive();
        Ok(())
    }

    /// The mixture over ProMP weights.
    pub fn mixture(&self) -> &Mixture<T, K, C, C1, W, S> {
        &self.mixture
    }

    /// The ProMP (basis and duration).
    pub fn promp(&self) -> &ProMp<T, D, B, W> {
        &self.promp
    }

    /// ProMP weights of the most likely component for `context`; returns that component.
    ///
    /// # Errors
    ///
    /// As [`Mixture::predict`]: a context that is not finite, or so far out that no likelihood or
    /// mean is representable.
    pub fn weights(&self, context: &[T; C], weights: &mut [T; W]) -> Result<usize, InputError> {
        self.mixture.predict(context, weights)
    }

    /// The trajectory of the most likely component for `context`, `position.len()` steps from
    /// phase 0 to 1 (see [`ProMp::trajectory`]). Returns the component.
    ///
    /// # Errors
    ///
    /// As [`ProMpModel::trajectory_by`].
    pub fn trajectory(
        &self,
        context: &[T; C],
        duration: Option<T>,
        position: &mut [[T; D]],
        velocity: &mut [[T; D]],
    ) -> Result<usize, InputError> {
        self.trajectory_by(context, Rule::MostLikely, duration, position, velocity)
    }

    /// [`ProMpModel::trajectory`] of the component `rule` picks.
    ///
    /// # Errors
    ///
    /// As [`Mixture::predict_by`]; and, from the ProMP, [`InputError::LengthMismatch`] for slices
    /// of different lengths, [`InputError::DurationUnknown`] or [`InputError::InvalidDuration`] for
    /// the duration, [`InputError::Overflow`] for weights that overflow.
    pub fn trajectory_by(
        &self,
        context: &[T; C],
        rule: Rule,
        duration: Option<T>,
        position: &mut [[T; D]],
        velocity: &mut [[T; D]],
    ) -> Result<usize, InputError> {
        let mut weights = [T::ZERO; W];
        let o = self.mixture.predict_by(context, rule, &mut weights)?;
        self.promp.trajectory(&weights, duration, position, velocity)?;
        Ok(o)
    }

    /// ProMP weights of the first component, in the order `rule` prefers them for `context`
    /// ([`Mixture::ranked_by`]), whose trajectory of `steps` states passes `check` at every step
    /// (`check(step, &state)`, the states [`ProMp::steps`] plays); returns that component. The
    /// check is the controller's: a collision test against known obstacles, a workspace bound;
    /// [`ProMpModel::weights_within_limits`] is this with joint limits. If the rule's choice
    /// passes, this is [`Mixture::predict_by`]. If no component passes:
    /// [`InputError::NoComponentPasses`], with `weights` holding the last one tried, and the
    /// controller must not start the movement. Each component tried costs one trajectory; all
    /// K may be tried, the unlikely ones last (a controller that wants to stop earlier walks
    /// [`Mixture::ranked_by`] itself, with the probabilities it returns).
    ///
    /// # Errors
    ///
    /// [`InputError::NoComponentPasses`] when no component's movement passes `check`: do not move.
    /// Otherwise as [`Mixture::ranked_by`] and [`ProMp::steps`].
    pub fn weights_passing(
        &self,
        context: &[T; C],
        rule: Rule,
        duration: Option<T>,
        steps: usize,
        weights: &mut [T; W],
        mut check: impl FnMut(usize, &State<T, D>) -> bool,
    ) -> Result<usize, InputError> {
        for &(o, _) in self.mixture.ranked_by(context, rule)?.iter() {
            self.mixture.expert_mean(o, context, weights)?;
            let mut states = self.promp.steps(weights, duration, steps)?.enumerate();
            if states.all(|(step, state)| check(step, &state)) {
                return Ok(o);
            }
        }
        Err(InputError::NoComponentPasses)
    }

    /// [`ProMpModel::weights_passing`] with the check that every state keeps `limits`
    /// ([`JointLimits::first_broken`]): a linear expert extrapolates, and near the edge of its
    /// data a component can ask for more than the robot allows.
    ///
    /// # Errors
    ///
    /// [`InputError::NoComponentPasses`] when every component's movement breaks `limits`: do not
    /// move. Otherwise as [`ProMpModel::weights_passing`].
    pub fn weights_within_limits(
        &self,
        context: &[T; C],
        rule: Rule,
        duration: Option<T>,
        steps: usize,
        limits: &JointLimits<T, D>,
        weights: &mut [T; W],
    ) -> Result<usize, InputError> {
        self.weights_passing(context, rule, duration, steps, weights, |_, state| {
            limits.first_broken(state).is_none()
        })
    }

    /// The first component in `rule`'s order whose whole movement of `steps` states passes
    /// every check of `clearance` ([`Clearance::admits_movement`]): the limits and the goal at
    /// every state, the robot clear of the obstacles at every state and along the straight
    /// joint-space steps between them. [`InputError::NoComponentPasses`] when none does, and
    /// the controller should not move.
    ///
    /// # Errors
    ///
    /// [`InputError::NoComponentPasses`] when no component's movement passes `clearance`: do not
    /// move. Otherwise as [`Mixture::ranked_by`] and [`ProMp::steps`].
    pub fn weights_clear<const N: usize>(
        &self,
        context: &[T; C],
        rule: Rule,
        duration: Option<T>,
        steps: usize,
        clearance: &Clearance<'_, T, D, N>,
        weights: &mut [T; W],
    ) -> Result<usize, InputError> {
        for &(o, _) in self.mixture.ranked_by(context, rule)?.iter() {
            self.mixture.expert_mean(o, context, weights)?;
            if clearance.admits_movement(self.promp.steps(weights, duration, steps)?, steps) {
                return Ok(o);
            }
        }
        Err(InputError::NoComponentPasses)
    }
}
