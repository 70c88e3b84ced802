"""The scikit-learn style estimators over the native module."""

from __future__ import annotations

import json
import warnings
from dataclasses import dataclass
from typing import Optional, Sequence, Union

import numpy as np

from . import _native


class ConvergenceWarning(UserWarning):
    """A mixture's fit stopped at ``max_iter`` before its objective changed by less than
    ``tol`` (scikit-learn's name for it; the CLI's summary says "NOT converged")."""


class FitWarning(UserWarning):
    """Something the fit adjusted or could not hold (n_eff lowered to fit K x n_eff in N, an
    alpha at its bound); the same text is in ``warnings_`` and the CLI's summary."""


def _floats(x, name: str) -> np.ndarray:
    """A C-contiguous float64 array (the native module reads it without copying twice)."""
    try:
        a = np.ascontiguousarray(x, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{name}: expected an array of numbers ({e})") from None
    return a


def _contexts(x) -> np.ndarray:
    """Contexts as N x C; a 1-D array is N contexts of one value each (as scikit-learn's
    estimators refuse it, and users of one-dimensional contexts expect it)."""
    a = _floats(x, "contexts")
    return a.reshape(-1, 1) if a.ndim == 1 else a


def _seed(random_state) -> int:
    """An integer seed; None is 0, so an unseeded fit is still reproducible."""
    if random_state is None:
        return 0
    if isinstance(random_state, (bool, np.bool_)) or not isinstance(random_state, (int, np.integer)):
        raise ValueError(f"random_state {random_state!r}: give an integer seed (or None for 0)")
    if random_state < 0:
        raise ValueError(f"random_state {random_state}: give a seed >= 0")
    return int(random_state)


def _n_eff(n_eff) -> Optional[str]:
    """n_eff as the CLI spells it: an int is a count, a float in (0, 1] a fraction, a string
    like "10%" a percentage."""
    if n_eff is None:
        return None
    if isinstance(n_eff, (bool, np.bool_)):
        raise ValueError(f"n_eff {n_eff!r}: give a count (100), a fraction (0.1) or a percentage ('10%')")
    if isinstance(n_eff, (int, np.integer)):
        return str(int(n_eff))
    if isinstance(n_eff, (float, np.floating)):
        return repr(float(n_eff))
    if isinstance(n_eff, str):
        return n_eff
    raise ValueError(f"n_eff {n_eff!r}: give a count (100), a fraction (0.1) or a percentage ('10%')")


@dataclass(frozen=True)
class Trajectory:
    """Trajectories for N contexts, as ``mlcur-train predict --trajectory`` writes them."""

    positions: np.ndarray
    """Joint positions, N x T x D."""
    velocities: np.ndarray
    """Joint velocities per second, N x T x D."""
    times: np.ndarray
    """Times of the T states in seconds."""
    weights: np.ndarray
    """The ProMP weights played, N x W."""
    component: np.ndarray
    """The component each trajectory comes from, N."""
    gating: np.ndarray
    """p(o|c), N x K."""


class _Params:
    """get_params / set_params over the constructor's parameters (scikit-learn's protocol, so
    ``sklearn.base.clone`` works without scikit-learn being a dependency)."""

    _param_names: Sequence[str] = ()

    def get_params(self, deep: bool = True) -> dict:
        return {name: getattr(self, name) for name in self._param_names}

    def set_params(self, **params):
        for name, value in params.items():
            if name not in self._param_names:
                raise ValueError(
                    f"invalid parameter {name!r} for {type(self).__name__}: "
                    f"valid ones are {', '.join(self._param_names)}"
                )
            setattr(self, name, value)
        return self

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.get_params().items())
        return f"{type(self).__name__}({args})"

    def __sklearn_tags__(self):
        """What scikit-learn (1.6 and later) asks of an estimator before cross_val_score,
        GridSearchCV and the like use it: fit needs the weights (2-D, any number of columns)
        beside the contexts (1-D or 2-D); not a classifier, so folds are plain k-fold. Imported
        here, so the package itself does not need scikit-learn."""
        from sklearn.utils import InputTags, Tags, TargetTags

        return Tags(
            estimator_type=None,
            target_tags=TargetTags(required=True, two_d_labels=True, multi_output=True),
            input_tags=InputTags(one_d_array=True, two_d_array=True),
        )


def _stack(trajectories, lengths, timestamps):
    """A list of demonstrations (each T_i x D, or T_i for one joint; the T_i may differ) as the
    stacked layout, (sum T_i) x D with its lengths; timestamps may be a list beside it. Arrays
    pass through unchanged, and so does a list with ``lengths`` (the stacked rows as a list)."""
    if not isinstance(trajectories, (list, tuple)) or lengths is not None:
        return trajectories, lengths, timestamps
    if not trajectories:
        raise ValueError("trajectories: the list is empty")
    demos = []
    for i, t in enumerate(trajectories):
        a = _floats(t, f"trajectories[{i}]")
        a = a.reshape(-1, 1) if a.ndim == 1 else a
        if a.ndim != 2:
            raise ValueError(f"trajectories[{i}] has shape {list(a.shape)}, expected (T, D)")
        if demos and a.shape[1] != demos[0].shape[1]:
            raise ValueError(
                f"trajectories[{i}] has {a.shape[1]} joints, trajectories[0] has {demos[0].shape[1]}"
            )
        demos.append(a)
    if isinstance(timestamps, (list, tuple)):
        if len(timestamps) != len(demos):
            raise ValueError(
                f"timestamps: {len(timestamps)} entries for {len(demos)} demonstrations"
            )
        stamps = [_floats(s, f"timestamps[{i}]").reshape(-1) for i, s in enumerate(timestamps)]
        for i, (s, a) in enumerate(zip(stamps, demos)):
            if len(s) != len(a):
                raise ValueError(f"timestamps[{i}] has {len(s)} entries, trajectories[{i}] {len(a)} rows")
        timestamps = np.concatenate(stamps)
    return np.concatenate(demos), [len(a) for a in demos], timestamps


def _project(trajectories, contexts, lengths, basis, timestamps, sample_period, basis_margin,
             bandwidth_factor, ridge):
    """The ProMP projection every estimator's ``fit_demos`` uses: (contexts, weights, the
    projection's handle, reconstruction RMSE)."""
    trajectories, lengths, timestamps = _stack(trajectories, lengths, timestamps)
    stamps = None if timestamps is None else _floats(timestamps, "timestamps").reshape(-1)
    if lengths is not None:
        lengths = [int(v) for v in np.asarray(lengths).reshape(-1)]
    w, c, promp, rmse = _native.project_demos(
        _floats(trajectories, "trajectories"),
        _contexts(contexts),
        lengths=lengths,
        timestamps=stamps,
        basis=int(basis),
        basis_margin=float(basis_margin),
        bandwidth_factor=float(bandwidth_factor),
        ridge=float(ridge),
        sample_period=None if sample_period is None else float(sample_period),
    )
    return c, w, promp, rmse


class _Estimator(_Params):
    """What every learner shares: fitting on weights or demonstrations, predicting, sampling,
    trajectories, scoring. Subclasses fit in ``_fit`` and keep the native model in ``model_``."""

    def _fit(self, contexts, weights, promp=None):
        raise NotImplementedError

    def _set_fitted(self, model):
        self.model_ = model
        self.n_components_ = model.n_components
        self.promp_ = model.promp

    def fit(self, contexts, weights):
        """Fits to contexts (N x C) and weights (N x W); returns self."""
        return self._fit(contexts, weights)

    def fit_demos(
        self,
        trajectories,
        contexts,
        lengths=None,
        basis: int = 20,
        *,
        timestamps=None,
        sample_period: Optional[float] = None,
        basis_margin: float = 0.05,
        bandwidth_factor: float = 2.0,
        ridge: float = 1e-6,
    ):
        """Projects demonstrations onto a ProMP basis of ``basis`` functions per joint and fits
        to the weights; returns self.

        ``trajectories`` is a list of N arrays T_i x D (lengths may differ), an N x T x D
        array (equal lengths), or the demonstrations stacked, (sum T_i) x D, with ``lengths``.
        ``timestamps`` (seconds, the same rows; a list beside a list) or ``sample_period``
        give the movement's duration, which velocities need.
        """
        c, w, promp, rmse = _project(trajectories, contexts, lengths, basis, timestamps,
                                     sample_period, basis_margin, bandwidth_factor, ridge)
        self._fit(c, w, promp=promp)
        self.projection_rmse_ = rmse
        return self

    def _model(self):
        model = getattr(self, "model_", None)
        if model is None:
            raise ValueError(f"this {type(self).__name__} is not fitted: call fit or fit_demos first")
        return model

    def predict(self, contexts) -> np.ndarray:
        """The most likely prediction for every context (a mixture's most likely component's
        mean, a flow's image of the base mean): weights, N x W."""
        return self._model().predict(_contexts(contexts), "mode", 0)[0]

    def predict_component(self, contexts) -> np.ndarray:
        """The most likely component of every context, N."""
        return self._model().predict(_contexts(contexts), "mode", 0)[1]

    def predict_proba(self, contexts) -> np.ndarray:
        """The gating p(o|c), N x K."""
        return self._model().predict(_contexts(contexts), "mode", 0)[2]

    def predict_trajectory(
        self,
        contexts,
        steps: int = 100,
        rule: str = "mode",
        duration: Optional[float] = None,
        random_state=None,
    ) -> Trajectory:
        """Trajectories of ``steps`` states for every context, played by the core's ProMP.

        ``rule`` is "mode", "peak" (mixtures) or "sample" (then seeded by ``random_state``);
        ``duration`` (seconds) defaults to the model's.
        """
        q, qd, times, (w, comp, gating) = self._model().trajectories(
            _contexts(contexts),
            int(steps),
            None if duration is None else float(duration),
            rule,
            _seed(random_state),
        )
        return Trajectory(q, qd, times, w, comp, gating)

    def sample(self, contexts, random_state=None):
        """One draw per context (a mixture: a component from the gating, then weights from its
        Gaussian). Returns (weights N x W, component N)."""
        w, comp, _ = self._model().predict(_contexts(contexts), "sample", _seed(random_state))
        return w, comp

    def score_samples(self, contexts, weights) -> np.ndarray:
        """ln p(w|c) of every pair."""
        return self._model().log_likelihood(_contexts(contexts), _floats(weights, "weights"))

    def score(self, contexts, weights) -> float:
        """The mean log-likelihood of the pairs. ML-Cur ignores data on purpose, so pairs
        outside every curriculum score very low: judge it by prediction error or the task."""
        return self._model().score(_contexts(contexts), _floats(weights, "weights"))


class _Mixture(_Estimator):
    """What ML-Cur, EM and EIM share: a mixture of linear experts, saved as a model file."""

    _method = ""

    def _fit_args(self) -> dict:
        raise NotImplementedError

    def _fit(self, contexts, weights, promp=None):
        c, w = _contexts(contexts), _floats(weights, "weights")
        args = self._fit_args()
        model, report, curricula = _native.fit(
            self._method,
            c,
            w,
            int(self.n_components),
            n_init=None if self.n_init is None else int(self.n_init),
            init=self.init,
            max_iter=int(self.max_iter),
            tol=float(self.tol),
            seed=_seed(self.random_state),
            reg_covar=float(self.reg_covar),
            covariance=bool(self.covariance),
            promp=promp,
            **args,
        )
        self._set_fitted(model)
        self.report_ = json.loads(report)
        r = self.report_
        self.converged_ = bool(r["converged"])
        self.n_iter_ = int(r["n_iter"])
        self.objective_ = r["trace"][-1]["objective"] if r["trace"] else float("nan")
        self.trace_ = {
            "objective": np.array([t["objective"] for t in r["trace"]]),
            "log_likelihood": np.array([t["avg_log_likelihood"] for t in r["trace"]]),
            "effective_samples": np.array([t["effective_samples"] for t in r["trace"]]),
            "alpha": np.array([t["alpha"] for t in r["trace"]]),
        }
        self.warnings_ = list(r["warnings"])
        if curricula is not None:
            self.curricula_ = curricula
            self.n_eff_ = r["n_eff"]
        # stacklevel 3: the user's fit or fit_demos call (_fit <- fit <- user).
        for message in self.warnings_:
            warnings.warn(message, FitWarning, stacklevel=3)
        # tol 0 asks for every iteration: not converging is then what was asked.
        if not self.converged_ and self.tol > 0:
            warnings.warn(
                f"{type(self).__name__} did not converge in {self.n_iter_} iterations (tol "
                f"{self.tol}): raise max_iter or tol",
                ConvergenceWarning,
                stacklevel=3,
            )
        return self

    def predict_peak(self, contexts) -> np.ndarray:
        """The mean of the component with the highest peak, ln p(o|c) - 1/2 ln |S_o|."""
        return self._model().predict(_contexts(contexts), "peak", 0)[0]

    def to_bytes(self, scalar: str = "f64", covariance: bool = True) -> bytes:
        """The model file's bytes (``scalar`` "f32" for firmware)."""
        return bytes(self._model().to_bytes(scalar, covariance))

    def save(self, path, scalar: str = "f64", covariance: bool = True) -> None:
        """Writes the model file atomically; ``covariance=False`` drops the expert covariances
        (smaller firmware files; no sampling or likelihood then)."""
        self._model().save(str(path), scalar, covariance)


class MlCur(_Mixture):
    """ML-Cur: a mixture of linear experts where every component picks its own curriculum.

    Parameters follow ``mlcur-train fit``: ``n_eff`` is the minimum number of effective
    samples per component (an int count, a float fraction of N or a string like "10%";
    None: 10 %, and all of the data for one component), ``alpha`` a static entropy scale
    instead, ``n_init`` restarts keeping the best objective (None: DEFAULT_N_INIT, one),
    ``init`` one of "kmeans", "kmeans-best", "random", "mixed", "local", "kmeans-samples",
    "kmeans-residuals" (None: "kmeans-best", the best of ten k-means++ clusterings),
    ``ablation`` names from "no-data-weights", "no-context-components",
    "no-responsibilities", ``gating`` what the context Gaussians are fitted to: "curricula"
    (the paper's), "responsibilities" (not in the paper: refitted after the fit to the
    demonstrations each expert explains) or "widened" (not in the paper: the curricula with a
    tenth of those responsibilities mixed in; None, the default).
    """

    _method = "mlcur"
    _param_names = (
        "n_components",
        "n_eff",
        "alpha",
        "adjust_n_eff",
        "max_iter",
        "tol",
        "n_init",
        "init",
        "random_state",
        "reg_covar",
        "ablation",
        "gating",
        "covariance",
    )

    def __init__(
        self,
        n_components: int = 2,
        n_eff: Union[int, float, str, None] = None,
        alpha: Optional[float] = None,
        adjust_n_eff: bool = False,
        max_iter: int = 50,
        tol: float = 1e-6,
        n_init: Optional[int] = None,
        init: Optional[str] = None,
        random_state: Optional[int] = None,
        reg_covar: float = 1e-6,
        ablation: Sequence[str] = (),
        gating: Optional[str] = None,
        covariance: bool = True,
    ):
        self.n_components = n_components
        self.n_eff = n_eff
        self.alpha = alpha
        self.adjust_n_eff = adjust_n_eff
        self.max_iter = max_iter
        self.tol = tol
        self.n_init = n_init
        self.init = init
        self.random_state = random_state
        self.reg_covar = reg_covar
        self.ablation = ablation
        self.gating = gating
        self.covariance = covariance

    def _fit_args(self) -> dict:
        if isinstance(self.ablation, str):
            ablation = [self.ablation]
        else:
            ablation = list(self.ablation)
        return {
            "n_eff": _n_eff(self.n_eff),
            "alpha": None if self.alpha is None else float(self.alpha),
            "adjust_n_eff": bool(self.adjust_n_eff),
            "ablation": ablation,
            "gating": None if self.gating is None else str(self.gating),
        }


class EM(_Mixture):
    """EM for the standard mixture of linear experts (softmax gating), the paper's baseline.
    Parameters as for :class:`MlCur`, plus ``gating_l2``, the gating's L2 penalty."""

    _method = "em"
    _param_names = (
        "n_components",
        "max_iter",
        "tol",
        "n_init",
        "init",
        "random_state",
        "reg_covar",
        "gating_l2",
        "covariance",
    )

    def __init__(
        self,
        n_components: int = 2,
        max_iter: int = 50,
        tol: float = 1e-6,
        n_init: Optional[int] = None,
        init: Optional[str] = None,
        random_state: Optional[int] = None,
        reg_covar: float = 1e-6,
        gating_l2: float = 1e-3,
        covariance: bool = True,
    ):
        self.n_components = n_components
        self.max_iter = max_iter
        self.tol = tol
        self.n_init = n_init
        self.init = init
        self.random_state = random_state
        self.reg_covar = reg_covar
        self.gating_l2 = gating_l2
        self.covariance = covariance

    def _fit_args(self) -> dict:
        return {"gating_l2": float(self.gating_l2)}


class EIM(_Mixture):
    """Expected Information Maximisation (Becker et al., ICLR 2020): a mixture of linear
    experts with softmax gating fitted by the I-projection, with a density-ratio discriminator,
    from EM's start. Its model is a model file like EM's, so it runs in firmware.

    ``max_iter`` EIM iterations; ``hidden``, ``learning_rate`` and ``batch_size`` are the
    discriminator network's. EIM runs all its iterations, so ``converged_`` is None; its trace
    holds, per iteration, ``model_phi`` (about -KL(q || p); 0 is a perfect I-projection),
    ``data_phi`` and ``discriminator_loss``.
    """

    _method = "eim"
    _param_names = (
        "n_components",
        "max_iter",
        "hidden",
        "learning_rate",
        "batch_size",
        "random_state",
        "reg_covar",
        "gating_l2",
        "covariance",
    )

    def __init__(
        self,
        n_components: int = 2,
        max_iter: int = 100,
        hidden: Sequence[int] = (64, 64),
        learning_rate: float = 1e-3,
        batch_size: int = 64,
        random_state: Optional[int] = None,
        reg_covar: float = 1e-6,
        gating_l2: float = 1e-3,
        covariance: bool = True,
    ):
        self.n_components = n_components
        self.max_iter = max_iter
        self.hidden = hidden
        self.learning_rate = learning_rate
        self.batch_size = batch_size
        self.random_state = random_state
        self.reg_covar = reg_covar
        self.gating_l2 = gating_l2
        self.covariance = covariance

    def _fit(self, contexts, weights, promp=None):
        model, report = _native.fit_eim(
            _contexts(contexts),
            _floats(weights, "weights"),
            int(self.n_components),
            max_iter=int(self.max_iter),
            hidden=_widths(self.hidden),
            learning_rate=float(self.learning_rate),
            batch_size=int(self.batch_size),
            seed=_seed(self.random_state),
            reg_covar=float(self.reg_covar),
            gating_l2=float(self.gating_l2),
            covariance=bool(self.covariance),
            promp=promp,
        )
        self._set_fitted(model)
        self.report_ = json.loads(report)
        trace = self.report_["trace"]
        self.n_iter_ = len(trace)
        self.converged_ = None
        self.trace_ = {key: np.array([t[key] for t in trace])
                       for key in ("model_phi", "data_phi", "discriminator_loss")}
        self.warnings_ = []
        return self


def _widths(hidden) -> list:
    """Hidden layer widths as a list of ints (a single int is one layer)."""
    if isinstance(hidden, (int, np.integer)) and not isinstance(hidden, (bool, np.bool_)):
        return [int(hidden)]
    try:
        return [int(h) for h in hidden]
    except (TypeError, ValueError):
        raise ValueError(f"hidden {hidden!r}: give the hidden layers' widths, e.g. (64, 64)") from None


class _Network(_Estimator):
    """What the MDN and the flow share: a network trained by maximum likelihood with Adam,
    stopped early on a held-out share, saved as a host model (safetensors; not for firmware).

    ``n_iter_`` is the epochs run, ``best_epoch_`` the one whose parameters were kept,
    ``converged_`` whether the held-out loss stopped improving before ``epochs``; ``trace_``
    holds ``train_loss`` and ``validation_loss`` per epoch."""

    _method = ""
    _net_names = (
        "hidden",
        "learning_rate",
        "weight_decay",
        "epochs",
        "batch_size",
        "validation",
        "patience",
        "random_state",
    )

    def _own_args(self) -> dict:
        raise NotImplementedError

    def _fit(self, contexts, weights, promp=None):
        model, report = _native.fit_network(
            self._method,
            _contexts(contexts),
            _floats(weights, "weights"),
            hidden=_widths(self.hidden),
            learning_rate=float(self.learning_rate),
            weight_decay=float(self.weight_decay),
            epochs=int(self.epochs),
            batch_size=int(self.batch_size),
            validation=float(self.validation),
            patience=int(self.patience),
            seed=_seed(self.random_state),
            promp=promp,
            **self._own_args(),
        )
        self._set_fitted(model)
        self.report_ = json.loads(report)
        r = self.report_
        self.n_iter_ = int(r["epochs"])
        self.best_epoch_ = int(r["best_epoch"])
        self.converged_ = bool(r["stopped_early"])
        self.trace_ = {
            "train_loss": np.array(r["train_loss"]),
            "validation_loss": np.array(r["validation_loss"]),
        }
        return self

    def to_bytes(self) -> bytes:
        """The host model's file bytes (the same model always gives the same bytes)."""
        return bytes(self._model().to_bytes())

    def save(self, path) -> None:
        """Writes the host model's safetensors file atomically."""
        self._model().save(str(path))


def _set_net(self, hidden, learning_rate, weight_decay, epochs, batch_size, validation, patience,
             random_state):
    self.hidden = hidden
    self.learning_rate = learning_rate
    self.weight_decay = weight_decay
    self.epochs = epochs
    self.batch_size = batch_size
    self.validation = validation
    self.patience = patience
    self.random_state = random_state


class MDN(_Network):
    """A mixture density network: an MLP from the context to K Gaussians (diagonal
    covariances) over the weights. ``predict`` is the most likely component's mean,
    ``predict_peak`` the mean of the component whose density is highest at its own mean."""

    _method = "mdn"
    _param_names = ("n_components",) + _Network._net_names

    def __init__(
        self,
        n_components: int = 2,
        hidden: Sequence[int] = (64, 64),
        learning_rate: float = 1e-3,
        weight_decay: float = 0.0,
        epochs: int = 3000,
        batch_size: int = 64,
        validation: float = 0.1,
        patience: int = 300,
        random_state: Optional[int] = None,
    ):
        self.n_components = n_components
        _set_net(self, hidden, learning_rate, weight_decay, epochs, batch_size, validation,
                 patience, random_state)

    def _own_args(self) -> dict:
        return {"n_components": int(self.n_components)}

    def predict_peak(self, contexts) -> np.ndarray:
        """The mean of the component with the highest peak, ln p(o|c) - 1/2 ln |S_o|."""
        return self._model().predict(_contexts(contexts), "peak", 0)[0]


class Flow(_Network):
    """A conditional normalising flow over the weights: ``couplings`` coupling layers with
    monotone couplings, the context an input of every conditioner. ``predict`` is the flow's
    image of the base mean; ``sample`` is exact."""

    _method = "flow"
    _param_names = ("couplings",) + _Network._net_names

    def __init__(
        self,
        couplings: int = 4,
        hidden: Sequence[int] = (64, 64),
        learning_rate: float = 1e-3,
        weight_decay: float = 0.0,
        epochs: int = 3000,
        batch_size: int = 64,
        validation: float = 0.1,
        patience: int = 300,
        random_state: Optional[int] = None,
    ):
        self.couplings = couplings
        _set_net(self, hidden, learning_rate, weight_decay, epochs, batch_size, validation,
                 patience, random_state)

    def _own_args(self) -> dict:
        return {"couplings": int(self.couplings)}


class KNN(_Params):
    """k-nearest neighbours: the mean of the k training samples with the nearest contexts."""

    _param_names = ("k",)

    def __init__(self, k: int = 1):
        self.k = k

    def fit(self, contexts, weights):
        c, w = _contexts(contexts), _floats(weights, "weights")
        # Validates now (shapes, finite values, k), as the other estimators do.
        _native.knn_predict(c, w, int(self.k), c[:1])
        self.contexts_, self.weights_ = c, w
        return self

    def predict(self, contexts) -> np.ndarray:
        if not hasattr(self, "contexts_"):
            raise ValueError("this KNN is not fitted: call fit first")
        return _native.knn_predict(self.contexts_, self.weights_, int(self.k), _contexts(contexts))


def load(path) -> _Estimator:
    """Reads a model file, fitted, with default parameters: an :class:`MlCur` (context
    gating) or an :class:`EM` (softmax gating; EIM's files too), or a host model's
    safetensors file as an :class:`MDN` or a :class:`Flow`."""
    with open(path, "rb") as f:
        head = f.read(64)
    if _native.is_host_model(head):
        model = _native.NetworkModel.load(str(path))
        if model.kind == "mdn":
            estimator = MDN(n_components=model.n_components)
        else:
            estimator = Flow()
        estimator._set_fitted(model)
        return estimator
    model = _native.Model.load(str(path))
    estimator = MlCur(n_components=model.n_components) if model.gating == "context" else EM(
        n_components=model.n_components
    )
    estimator._set_fitted(model)
    return estimator
