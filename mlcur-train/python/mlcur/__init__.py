"""ML-Cur from Python: fit mixtures of linear experts on demonstrations, predict trajectories,
save model files for firmware; the paper's baselines (EM, EIM, an MDN, a conditional flow,
k-NN) beside it.

The estimators follow scikit-learn's conventions (constructor parameters only, ``fit`` returns
``self``, fitted attributes end in ``_``, ``get_params``/``set_params``), and every number is
computed by the Rust library behind the ``mlcur-train`` command line, so the same data and seed
give the same model file bytes and the same predictions there and here.

Example::

    import mlcur
    model = mlcur.MlCur(n_components=2, random_state=0).fit_demos(trajectories, contexts)
    paths = model.predict_trajectory(new_contexts, steps=100)
    model.save("skill.mlcur", scalar="f32", covariance=False)
"""

from ._estimators import (
    EIM,
    EM,
    KNN,
    MDN,
    ConvergenceWarning,
    FitWarning,
    Flow,
    MlCur,
    Trajectory,
    load,
)
from ._native import DEFAULT_N_INIT, __version__, set_max_memory

__all__ = [
    "MlCur",
    "EM",
    "EIM",
    "MDN",
    "Flow",
    "KNN",
    "Trajectory",
    "load",
    "set_max_memory",
    "ConvergenceWarning",
    "FitWarning",
    "DEFAULT_N_INIT",
    "__version__",
]
