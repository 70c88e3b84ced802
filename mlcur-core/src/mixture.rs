//! The ML-Cur mixture: a categorical prior p(o), a Gaussian context distribution p(c|o) per
//! component (whose Bayes inversion is the gating p(o|c)), and linear-Gaussian experts
//! p(w|c,o) = N(A_o^T [c; 1], S_o).

use nalgebra::SMatrix;

use crate::error::InputError;
use crate::inference;
use crate::real::Real;

/// A mixture of `K` linear experts over contexts of dimension `C` (`C1 = C + 1`) predicting
/// vectors of dimension `W`. `S` is the side of the stored expert covariance factor: `W` to
/// sample with noise, or 0 to store none (the firmware default: it needs W^2 values per component).
///
/// ```
/// use mlcur_core::{ProMpModel, Rule};
///
/// let file = include_bytes!("../../models/golden-promp-f32.mlcur");
/// // 3 components, 2-D context (C1 = 3), 2 joints x 4 basis functions (W = 8), no covariance.
/// let mut model = ProMpModel::<f32, 3, 2, 3, 2, 4, 8, 0>::zeroed();
/// model.decode_into(file)?;
/// let mixture = model.mixture();
/// let mut gating = [0.0f32; 3];
/// let best = mixture.gating(&[0.5, -0.5], &mut gating)?;     // p(o|c), summing to 1
/// let mut weights = [0.0f32; 8];
/// assert_eq!(mixture.predict(&[0.5, -0.5], &mut weights)?, best);
/// // Sampling takes the caller's random numbers: a uniform for the component, normals for the
/// // expert's noise (none here: the file has no covariances).
/// let o = mixture.sample(&[0.5, -0.5], 0.3, &[], &mut weights)?;
/// assert!(o < 3);
/// # Ok::<(), Box<dyn core::error::Error>>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Mixture<
    T,
    const K: usize,
    const C: usize,
    const C1: usize,
    const W: usize,
    const S: usize,
> {
    /// p(o), as stored in the file.
    pub(crate) prior: [T; K],
    /// ln p(o). Derived on decode.
    pub(crate) log_prior: [T; K],
    /// Per-dimension range of the training contexts.
    pub(crate) context_lower: [T; C],
    pub(crate) context_upper: [T; C],
    /// Mean of p(c|o).
    pub(crate) context_mean: [[T; C]; K],
    /// Lower Cholesky factor L of the precision of p(c|o) (precision = L L^T).
    pub(crate) context_precision: [SMatrix<T, C, C>; K],
    /// ln of the normaliser of p(c|o): -C/2 ln(2 pi) + sum ln L_ii. Derived on decode.
    pub(crate) context_log_norm: [T; K],
    /// A_o: column j holds the C slopes then the bias of output j.
    pub(crate) expert: [SMatrix<T, C1, W>; K],
    /// Lower Cholesky factor of the expert covariance S_o (S = W), or nothing (S = 0).
    pub(crate) expert_covariance: [SMatrix<T, S, S>; K],
    /// 1/2 ln |S_o|: from the factor (S = W) or as stored in the file; valid if `has_log_det`.
    pub(crate) expert_half_log_det: [T; K],
    /// 2 (C + 1) max |A_o|: with max(1, max |c|) it bounds every entry of the expert mean and
    /// its partial sums, so a finite product proves the mean finite without checking it.
    pub(crate) expert_bound: [T; K],
    /// Whether `expert_half_log_det` is known, so [`Rule::HighestPeak`] can be used.
    pub(crate) has_log_det: bool,
    /// Softmax gating weights g_o (slopes, then bias); used when `softmax` is set.
    pub(crate) gating_weights: [[T; C1]; K],
    /// Softmax gating (an EM-trained standard mixture of experts) instead of context Gaussians.
    pub(crate) softmax: bool,
}

/// Which component a deterministic prediction takes its mean from.
///
/// ```
/// use mlcur_core::{InputError, ProMpModel, Rule};
///
/// let file = include_bytes!("../../models/golden-promp-f32.mlcur");
/// // 3 components, 2-D context (C1 = 3), 2 joints x 4 basis functions (W = 8), no covariance.
/// let mut model = ProMpModel::<f32, 3, 2, 3, 2, 4, 8, 0>::zeroed();
/// model.decode_into(file)?;
/// let mut weights = [0.0f32; 8];
/// model.mixture().predict_by(&[0.5, -0.5], Rule::MostLikely, &mut weights)?;
/// // The highest peak needs 1/2 ln |S_o|, which this version-1 file does not store.
/// let peak = model.mixture().predict_by(&[0.5, -0.5], Rule::HighestPeak, &mut weights);
/// assert_eq!(peak, Err(InputError::LogDetUnknown));
/// # Ok::<(), Box<dyn core::error::Error>>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum Rule {
    /// The most likely component, argmax_o p(o|c): the paper's rule.
    #[default]
    MostLikely,
    /// The component whose term of p(w|c) is highest at its own mean,
    /// argmax_o ln p(o|c) - 1/2 ln |S_o|. A sharp expert close behind a broad one wins: on
    /// versatile data the broad ones are those stretched over several ways of solving the task.
    /// Needs the expert covariances or their stored log-determinants
    /// ([`Mixture::has_log_det`]).
    HighestPeak,
}

impl<T: Real, const K: usize, const C: usize, const C1: usize, const W: usize, const S: usize>
    Mixture<T, K, C, C1, W, S>
{
    pub(crate) const SHAPE: () = {
        assert!(K > 0, "a mixture needs at least one component");
        assert!(W > 0, "the output needs at least one dimension");
        assert!(C1 == C + 1, "C1 must equal C + 1");
        assert!(S == 0 || S == W, "S must be 0 (no covariance) or W");
    };

    /// All-zero placeholder: the initial value of a `static` (it lives in `.bss`, costing no
    /// flash) before a model file is decoded into it. It is inert: uniform gating, zero output.
    pub const fn zeroed() -> Self {
        let () = Self::SHAPE;
        Mixture {
            prior: [T::ZERO; K],
            log_prior: [T::ZERO; K],
            context_lower: [T::ZERO; C],
            context_upper: [T::ZERO; C],
            context_mean: [[T::ZERO; C]; K],
            context_precision: [SMatrix::from_array_storage(nalgebra::ArrayStorage(
                [[T::ZERO; C]; C],
            )); K],
            context_log_norm: [T::ZERO; K],
            expert: [SMatrix::from_array_storage(nalgebra::ArrayStorage([[T::ZERO; C1]; W])); K],
            expert_covariance: [SMatrix::from_array_storage(nalgebra::ArrayStorage(
                [[T::ZERO; S]; S],
            )); K],
            expert_half_log_det: [T::ZERO; K],
            expert_bound: [T::ZERO; K],
            has_log_det: false,
            gating_weights: [[T::ZERO; C1]; K],
            softmax: false,
        }
    }

    /// Whether an expert covariance is stored (S = W), so [`Mixture::sample`] adds noise.
    pub const fn has_covariance() -> bool {
        S > 0
    }

    /// Whether 1/2 ln |S_o| is known (stored covariance, or a file that stores the
    /// log-determinants), so [`Rule::HighestPeak`] is available.
    pub fn has_log_det(&self) -> bool {
        self.has_log_det
    }

    /// 1/2 ln |S_o| of component `o`, if known.
    ///
    /// # Errors
    ///
    /// [`InputError::ComponentOutOfRange`] when `o >= K`.
    pub fn expert_half_log_det(&self, o: usize) -> Result<Option<T>, InputError> {
        let o = check_component::<K>(o)?;
        Ok(self.has_log_det.then(|| self.expert_half_log_det[o]))
    }

    /// How this model computes its gating.
    pub fn gating_kind(&self) -> crate::dims::Gating {
        if self.softmax { crate::dims::Gating::Softmax } else { crate::dims::Gating::Context }
    }

    /// Prior p(o); `None` for softmax-gated models (they have none) or `o` >= K.
    pub fn prior(&self, o: usize) -> Option<T> {
        if self.softmax { None } else { self.prior.get(o).copied() }
    }

    /// Range of the training contexts, per dimension: (lower, upper).
    pub fn context_bounds(&self) -> (&[T; C], &[T; C]) {
        (&self.context_lower, &self.context_upper)
    }

    /// Whether every entry of `context` lies inside the training range.
    pub fn in_training_range(&self, context: &[T; C]) -> bool {
        context
            .iter()
            .zip(self.context_lower.iter().zip(&self.context_upper))
            .all(|(&c, (&lo, &hi))| c >= lo && c <= hi)
    }

    /// Clamps `context` into the training range (a policy the caller may choose for contexts the
    /// model has never seen). NaN entries become the lower bound.
    pub fn clamp_to_training_range(&self, context: &mut [T; C]) {
        for (c, (&lo, &hi)) in
            context.iter_mut().zip(self.context_lower.iter().zip(&self.context_upper))
        {
            if *c > hi {
                *c = hi;
            } else if *c >= lo {
                // inside
            } else {
                *c = lo; // below, or NaN
            }
        }
    }

    /// Mean of the context Gaussian of component `o`.
    ///
    /// # Errors
    ///
    /// [`InputError::ComponentOutOfRange`] when `o >= K`.
    pub fn context_mean(&self, o: usize) -> Result<&[T; C], InputError> {
        Ok(&self.context_mean[check_component::<K>(o)?])
    }

    /// Lower Cholesky factor of the context precision of component `o`.
    ///
    /// # Errors
    ///
    /// [`InputError::ComponentOutOfRange`] when `o >= K`.
    pub fn context_precision_cholesky(&self, o: usize) -> Result<&SMatrix<T, C, C>, InputError> {
        Ok(&self.context_precision[check_component::<K>(o)?])
    }

    /// Expert matrix A_o of component `o` (column j: slopes, then bias, of output j).
    ///
    /// # Errors
    ///
    /// [`InputError::ComponentOutOfRange`] when `o >= K`.
    pub fn expert_matrix(&self, o: usize) -> Result<&SMatrix<T, C1, W>, InputError> {
        Ok(&self.expert[check_component::<K>(o)?])
    }

    /// Lower Cholesky factor of the expert covariance of component `o` (empty when S = 0).
    ///
    /// # Errors
    ///
    /// [`InputError::ComponentOutOfRange`] when `o >= K`.
    pub fn expert_covariance_cholesky(&self, o: usize) -> Result<&SMatrix<T, S, S>, InputError> {
        Ok(&self.expert_covariance[check_component::<K>(o)?])
    }

    /// Unnormalised log gating: ln p(c|o) + ln p(o) (context gating) or g_o^T [c; 1] (softmax),
    /// a very negative number where the value overflows. Returns the maximum.
    fn joint_log(&self, context: &[T; C], out: &mut [T; K]) -> Result<T, InputError> {
        for (index, c) in context.iter().enumerate() {
            if !c.is_finite() {
                return Err(InputError::NonFiniteContext { index });
            }
        }
        let mut diff = [T::ZERO; C];
        // A finite context with a finite model only fails to give a finite value by overflow:
        // the component is infinitely far away (or infinitely unlikely).
        let mut reach = inference::Reach::default();
        for o in 0..K {
            let v = if self.softmax {
                inference::softmax_logit(&self.gating_weights[o], context)
            } else {
                inference::context_log_joint(
                    context,
                    &self.context_mean[o],
                    self.context_precision[o].as_slice(),
                    self.log_prior[o],
                    self.context_log_norm[o],
                    &mut diff,
                )
            };
            reach.include(v, &mut out[o]);
        }
        reach.max().ok_or(InputError::ContextOutOfRange)
    }

    /// Gating p(o|c) into `gating`, with a log-sum-exp per context: a context far from every
    /// component still gives a distribution (the nearest component in Mahalanobis terms wins).
    /// Returns the most likely component.
    ///
    /// # Errors
    ///
    /// [`InputError::NonFiniteContext`] for a NaN or infinite context entry;
    /// [`InputError::ContextOutOfRange`] when the context is so far from every component that no
    /// likelihood is representable.
    pub fn gating(&self, context: &[T; C], gating: &mut [T; K]) -> Result<usize, InputError> {
        let max = self.joint_log(context, gating)?;
        inference::normalise(gating, max);
        Ok(inference::argmax(gating))
    }

    /// ln p(o|c) for every component (finite; -inf is replaced by a very negative finite value).
    ///
    /// # Errors
    ///
    /// [`InputError::NonFiniteContext`] or [`InputError::ContextOutOfRange`], as
    /// [`Mixture::gating`].
    pub fn log_gating(
        &self,
        context: &[T; C],
        log_gating: &mut [T; K],
    ) -> Result<usize, InputError> {
        let max = self.joint_log(context, log_gating)?;
        inference::log_normalise(log_gating, max);
        Ok(inference::argmax(log_gating))
    }

    /// Components ordered from most to least likely for `context`, with their gating
    /// probability: a controller whose first choice fails a check (a collision test, a joint
    /// limit) can fall back to the next mode without another gating pass.
    ///
    /// # Errors
    ///
    /// [`InputError::NonFiniteContext`] or [`InputError::ContextOutOfRange`], as
    /// [`Mixture::gating`].
    pub fn ranked(&self, context: &[T; C]) -> Result<heapless::Vec<(usize, T), K>, InputError> {
        self.ranked_by(context, Rule::MostLikely)
    }

    /// Components in the order `rule` prefers them for `context` (its choice first), each with
    /// its gating probability p(o|c): the fallback order that goes with [`Mixture::choose`].
    ///
    /// # Errors
    ///
    /// As [`Mixture::gating`]; and [`InputError::LogDetUnknown`] for [`Rule::HighestPeak`] on a
    /// model whose file stores neither covariances nor log-determinants.
    pub fn ranked_by(
        &self,
        context: &[T; C],
        rule: Rule,
    ) -> Result<heapless::Vec<(usize, T), K>, InputError> {
        let mut gating = [T::ZERO; K];
        let keys = match rule {
            Rule::MostLikely => {
                self.gating(context, &mut gating)?;
                gating.map(Some)
            }
            Rule::HighestPeak => {
                let (keys, max) = self.peak_scores(context, &mut gating)?;
                inference::normalise(&mut gating, max);
                keys
            }
        };
        // Each component's place is the number of components ranked before it: those with a
        // better key, and those with an equal key and a lower index (components out of reach,
        // None, go last). Placing by counting moves nothing, so no memmove is linked into the
        // firmware; K is small.
        // A key that is not finite (an overflow) counts as out of reach, so `before` is a strict
        // order and every place is taken once.
        let keys = keys.map(|k| k.filter(|v| v.is_finite()));
        let before = |q: usize, o: usize| match (keys[q], keys[o]) {
            (Some(a), Some(b)) => a > b || (a == b && q < o),
            (Some(_), None) => true,
            (None, Some(_)) => false,
            (None, None) => q < o,
        };
        let mut order = [0usize; K];
        for o in 0..K {
            let place = (0..K).filter(|&q| q != o && before(q, o)).count();
            order[place] = o;
        }
        let mut ranked = heapless::Vec::<(usize, T), K>::new();
        for &o in &order {
            // K slots for K components: the push cannot fail.
            let _ = ranked.push((o, gating[o]));
        }
        Ok(ranked)
    }

    /// ln p(c|o) + ln p(o) - 1/2 ln |S_o| per component (unnormalised: ranks as
    /// ln p(o|c) - 1/2 ln |S_o| does), `None` where the likelihood overflowed; the unnormalised
    /// log gating goes into `joint`, and its maximum is returned.
    fn peak_scores(
        &self,
        context: &[T; C],
        joint: &mut [T; K],
    ) -> Result<([Option<T>; K], T), InputError> {
        if !self.has_log_det {
            return Err(InputError::LogDetUnknown);
        }
        let max = self.joint_log(context, joint)?;
        let mut scores = [None; K];
        inference::peak_scores(joint, &self.expert_half_log_det, &mut scores);
        Ok((scores, max))
    }

    /// Expert mean A_o^T [c; 1] of component `o` into `out`.
    ///
    /// # Errors
    ///
    /// [`InputError::ComponentOutOfRange`] when `o >= K`, [`InputError::NonFiniteContext`] for a
    /// NaN or infinite context entry, [`InputError::ContextOutOfRange`] when the mean is not
    /// representable in `T`.
    pub fn expert_mean(
        &self,
        o: usize,
        context: &[T; C],
        out: &mut [T; W],
    ) -> Result<(), InputError> {
        let o = check_component::<K>(o)?;
        for (index, c) in context.iter().enumerate() {
            if !c.is_finite() {
                return Err(InputError::NonFiniteContext { index });
            }
        }
        self.expert_mean_unchecked_inputs(o, context, out)
    }

    /// The mean for a checked context; a context so far out that the mean overflows is
    /// [`InputError::ContextOutOfRange`], with `out` set to zeros (never a partial result).
    #[inline]
    fn expert_mean_unchecked_inputs(
        &self,
        o: usize,
        context: &[T; C],
        out: &mut [T; W],
    ) -> Result<(), InputError> {
        inference::expert_mean(self.expert[o].as_slice(), context, out);
        let mut largest = T::ONE;
        for &c in context {
            largest = if c.abs() > largest { c.abs() } else { largest };
        }
        if (self.expert_bound[o] * largest).is_finite() {
            return Ok(());
        }
        finite_or_zeroed(out, InputError::ContextOutOfRange)
    }

    /// Deterministic prediction: the mean of the most likely component. Returns that component.
    ///
    /// # Errors
    ///
    /// As [`Mixture::gating`] and [`Mixture::expert_mean`]: a context that is not finite, or so far
    /// out that no likelihood or mean is representable.
    pub fn predict(&self, context: &[T; C], out: &mut [T; W]) -> Result<usize, InputError> {
        self.predict_by(context, Rule::MostLikely, out)
    }

    /// The component `rule` picks for `context`.
    ///
    /// # Errors
    ///
    /// As [`Mixture::ranked_by`].
    pub fn choose(&self, context: &[T; C], rule: Rule) -> Result<usize, InputError> {
        match rule {
            Rule::MostLikely => {
                let mut gating = [T::ZERO; K];
                self.gating(context, &mut gating)
            }
            Rule::HighestPeak => {
                let mut joint = [T::ZERO; K];
                let (scores, _) = self.peak_scores(context, &mut joint)?;
                // joint_log succeeded, so at least one component took part.
                Ok(inference::best_scored(&scores).unwrap_or(0))
            }
        }
    }

    /// Deterministic prediction by `rule`: the mean of the component it picks, into `out`.
    /// Returns that component.
    ///
    /// # Errors
    ///
    /// As [`Mixture::ranked_by`] and [`Mixture::expert_mean`].
    pub fn predict_by(
        &self,
        context: &[T; C],
        rule: Rule,
        out: &mut [T; W],
    ) -> Result<usize, InputError> {
        let o = self.choose(context, rule)?;
        self.expert_mean_unchecked_inputs(o, context, out)?;
        Ok(o)
    }

    /// Stochastic prediction: o ~ p(o|c) by inverse CDF of `uniform` (finite; clamped to [0, 1)),
    /// then w = A_o^T [c; 1] + L_o `normal` with `normal` standard-normal numbers (ignored when
    /// S = 0, where the sample is the component mean). The caller brings the random numbers, so
    /// the core needs no RNG. Returns the component drawn.
    ///
    /// # Errors
    ///
    /// As [`Mixture::predict`]; and [`InputError::NonFiniteUniform`] or
    /// [`InputError::NonFiniteNoise`] when the caller's random numbers are not finite.
    pub fn sample(
        &self,
        context: &[T; C],
        uniform: T,
        normal: &[T; S],
        out: &mut [T; W],
    ) -> Result<usize, InputError> {
        if !uniform.is_finite() {
            return Err(InputError::NonFiniteUniform);
        }
        for (index, z) in normal.iter().enumerate() {
            if !z.is_finite() {
                return Err(InputError::NonFiniteNoise { index });
            }
        }
        let mut gating = [T::ZERO; K];
        let mode = self.gating(context, &mut gating)?;
        let o = inference::pick(&gating, uniform, mode);
        self.expert_mean_unchecked_inputs(o, context, out)?;
        inference::add_noise(self.expert_covariance[o].as_slice(), normal, out);
        finite_or_zeroed(out, InputError::Overflow)?;
        Ok(o)
    }
}

/// `Ok` when every value is finite; otherwise zeros `values` and returns `error`, so no caller
/// ever sees NaN, infinity or half a result.
#[cold]
#[inline(never)]
fn finite_or_zeroed<T: Real>(values: &mut [T], error: InputError) -> Result<(), InputError> {
    if values.iter().all(|v| v.is_finite()) {
        return Ok(());
    }
    for v in values.iter_mut() {
        *v = T::ZERO;
    }
    Err(error)
}

#[inline]
pub(crate) fn check_component<const K: usize>(o: usize) -> Result<usize, InputError> {
    if o < K { Ok(o) } else { Err(InputError::ComponentOutOfRange { component: o, count: K }) }
}
