"""The Python package against the mlcur-train CLI: same data and seed, same bytes and bits."""

import os
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import mlcur

ROOT = Path(__file__).resolve().parents[3]
CLI = os.environ.get("MLCUR_TRAIN_BIN", str(ROOT / "target" / "release" / "mlcur-train"))


def cli(*args, ok=True):
    out = subprocess.run([CLI, *map(str, args)], capture_output=True, text=True)
    if ok:
        assert out.returncode == 0, out.stderr
    else:
        assert out.returncode != 0, out.stdout
    return out


def samples(n=400, seed=0):
    """Two linear modes over a 2-D context (70 % / 30 %), with a little noise."""
    rng = np.random.default_rng(seed)
    c = rng.uniform(0.0, 1.0, size=(n, 2))
    mode = rng.uniform(size=n) < 0.7
    w = np.stack([c[:, 0] + 2 * c[:, 1], c[:, 0] - c[:, 1], np.ones(n)], axis=1)
    w = np.where(mode[:, None], w, -w) + 0.01 * rng.normal(size=(n, 3))
    return c, w


def demos(n=60, t=40, seed=1):
    """n demonstrations of 2 joints, T steps each, as numpy's (n, T, D) array: a bump up for
    contexts below 0.5, down above."""
    rng = np.random.default_rng(seed)
    c = rng.uniform(0.0, 1.0, size=(n, 1))
    z = np.linspace(0.0, 1.0, t)
    sign = np.where(c[:, 0] < 0.5, 1.0, -1.0)
    q0 = sign[:, None] * (0.5 + c) * np.sin(np.pi * z)[None, :]
    q1 = -0.5 * q0 + 0.1 * c
    return np.stack([q0, q1], axis=2), c


def same_bits(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


@pytest.fixture
def sample_files(tmp_path):
    c, w = samples()
    path = tmp_path / "train.npz"
    np.savez(path, contexts=c, samples=w)
    return c, w, path


def test_a_model_saved_from_python_has_the_cli_bytes_and_the_reverse(sample_files, tmp_path):
    c, w, path = sample_files
    for method, cls in [("mlcur", mlcur.MlCur), ("em", mlcur.EM)]:
        est = cls(n_components=2, random_state=3).fit(c, w)
        cli_model = tmp_path / f"cli-{method}.mlcur"
        cli("fit", "--samples", path, "--method", method, "-k", 2, "--seed", 3, "--out", cli_model, "-q")
        assert est.to_bytes() == cli_model.read_bytes(), method
        py_model = tmp_path / f"py-{method}.mlcur"
        est.save(py_model)
        assert py_model.read_bytes() == cli_model.read_bytes()
        # f32 without covariances, as firmware takes it: `convert` gives the same file.
        fw = tmp_path / f"fw-{method}.mlcur"
        est.save(fw, scalar="f32", covariance=False)
        conv = tmp_path / f"conv-{method}.mlcur"
        cli("convert", "--model", cli_model, "--out", conv, "--scalar", "f32", "--no-covariance")
        assert fw.read_bytes() == conv.read_bytes()
        # The reverse: the CLI's file read in Python writes the same bytes back.
        back = mlcur.load(cli_model)
        assert isinstance(back, cls)
        assert back.to_bytes() == cli_model.read_bytes()


def test_eim_mdn_and_flow_have_the_cli_bytes_and_predict(sample_files, tmp_path):
    c, w, path = sample_files
    cases = [
        ("eim", mlcur.EIM(n_components=2, max_iter=3, random_state=3), ["-k", 2, "--max-iter", 3], "mlcur"),
        ("mdn", mlcur.MDN(n_components=2, epochs=30, random_state=3), ["-k", 2, "--epochs", 30], "safetensors"),
        ("flow", mlcur.Flow(epochs=30, random_state=3), ["--epochs", 30], "safetensors"),
    ]
    for method, est, flags, ext in cases:
        est.fit(c, w)
        cli_model = tmp_path / f"cli-{method}.{ext}"
        cli("fit", "--samples", path, "--method", method, *flags, "--seed", 3, "--out", cli_model, "-q")
        assert est.to_bytes() == cli_model.read_bytes(), method
        py_model = tmp_path / f"py-{method}.{ext}"
        est.save(py_model)
        # EIM's file is a softmax-gated mixture like EM's, and loads as one.
        back = mlcur.load(py_model)
        assert type(back) is (mlcur.EM if method == "eim" else type(est)), method
        assert back.to_bytes() == cli_model.read_bytes(), method
        # The CLI's predictions of its file are the package's, bit for bit.
        test_c = tmp_path / f"test-{method}.npy"
        np.save(test_c, c[:20])
        out = tmp_path / f"pred-{method}.npy"
        cli("predict", "--model", cli_model, "--contexts", test_c, "--out", out)
        assert same_bits(est.predict(c[:20]), np.load(out)), method
        draws, comp = est.sample(c[:20], random_state=1)
        assert draws.shape == (20, 3) and comp.shape == (20,)
        assert np.isfinite(est.score(c, w)), method
        assert est.n_iter_ >= 1 and len(next(iter(est.trace_.values()))) == est.n_iter_
    # What the fits tell: EIM runs all its iterations; a network may stop early.
    eim, mdn, flow = (e for _, e, _, _ in cases)
    assert eim.converged_ is None and eim.n_iter_ == 3
    assert isinstance(mdn.converged_, bool) and 1 <= mdn.best_epoch_ <= mdn.n_iter_ <= 30
    assert mdn.predict_peak(c[:5]).shape == (5, 3)
    assert flow.n_components_ == 1 and flow.predict_proba(c[:5]).shape == (5, 1)


def test_a_flow_fitted_on_demonstrations_plays_trajectories():
    traj, c = demos()
    flow = mlcur.Flow(epochs=40, random_state=0).fit_demos(traj, c, basis=6, sample_period=0.01)
    paths = flow.predict_trajectory(c[:4], steps=25)
    assert paths.positions.shape == (4, 25, 2) and paths.velocities.shape == (4, 25, 2)
    assert np.all(np.isfinite(paths.positions)) and flow.promp_["joints"] == 2
    with pytest.raises(ValueError, match="highest-peak rule"):
        flow.predict_trajectory(c[:4], rule="peak")


def test_bad_network_parameters_are_refused_by_name(sample_files):
    from sklearn.base import clone

    c, w, _ = sample_files
    with pytest.raises(ValueError, match="hidden"):
        mlcur.MDN(hidden=()).fit(c, w)
    with pytest.raises(ValueError, match="hidden"):
        mlcur.MDN(hidden="wide").fit(c, w)
    with pytest.raises(ValueError, match="couplings"):
        mlcur.Flow(couplings=1).fit(c, w)
    with pytest.raises(ValueError, match="invalid parameter 'couplings' for MDN"):
        mlcur.MDN().set_params(couplings=3)
    twin = clone(mlcur.Flow(couplings=6, hidden=(32,), random_state=2))
    assert twin.get_params()["couplings"] == 6 and twin.get_params()["hidden"] == (32,)


def test_demonstrations_fit_the_cli_model_in_both_layouts(tmp_path):
    traj, c = demos()
    path = tmp_path / "demos.npz"
    np.savez(path, trajectories=traj, contexts=c)
    model = tmp_path / "cli.mlcur"
    cli("fit", "--demos", path, "-k", 2, "--n-eff", 15, "--basis", 8, "--sample-period", 0.01, "--out", model, "-q")
    est = mlcur.MlCur(n_components=2, n_eff=15).fit_demos(traj, c, basis=8, sample_period=0.01)
    assert est.to_bytes() == model.read_bytes()
    # Stacked with lengths: the same model.
    stacked = traj.reshape(-1, 2)
    est2 = mlcur.MlCur(n_components=2, n_eff=15).fit_demos(
        stacked, c, lengths=[traj.shape[1]] * len(c), basis=8, sample_period=0.01
    )
    assert est2.to_bytes() == model.read_bytes()
    # A list of demonstrations: the same model.
    est3 = mlcur.MlCur(n_components=2, n_eff=15).fit_demos(list(traj), c, basis=8, sample_period=0.01)
    assert est3.to_bytes() == model.read_bytes()
    assert est.curricula_.shape == (len(c), 2)
    assert np.allclose(est.curricula_.sum(axis=0), 1.0)
    assert est.promp_["joints"] == 2 and len(est.promp_["centres"]) == 8
    assert est.projection_rmse_ < 1e-2


def test_a_list_of_demonstrations_of_different_lengths_fits_as_the_cli_folder(tmp_path):
    traj, c = demos(n=30)
    # Cut every demonstration to its own length, with timestamps of a 10 ms period.
    cut = [traj[i, : 25 + i % 11] for i in range(len(c))]
    stamps = [0.01 * np.arange(len(t)) for t in cut]
    folder = tmp_path / "demos"
    folder.mkdir()
    rows = ["file,c"]
    for i, (t, s) in enumerate(zip(cut, stamps)):
        np.savetxt(folder / f"d{i}.csv", np.column_stack([s, t]), delimiter=",", header="t,q0,q1", comments="")
        rows.append(f"d{i}.csv,{float(c[i, 0])!r}")
    (folder / "contexts.csv").write_text("\n".join(rows) + "\n")
    model = tmp_path / "cli.mlcur"
    cli("fit", "--demos", folder, "-k", 2, "--n-eff", 10, "--basis", 8, "--out", model, "-q")
    est = mlcur.MlCur(n_components=2, n_eff=10).fit_demos(cut, c, basis=8, timestamps=stamps)
    assert est.to_bytes() == model.read_bytes()
    # The same stacked by hand, with lengths.
    stacked = mlcur.MlCur(n_components=2, n_eff=10).fit_demos(
        np.concatenate(cut), c, lengths=[len(t) for t in cut], basis=8, timestamps=np.concatenate(stamps)
    )
    assert stacked.to_bytes() == est.to_bytes()
    # What does not fit together is named.
    with pytest.raises(ValueError, match=r"trajectories\[2\] has 1 joints, trajectories\[0\] has 2"):
        mlcur.MlCur().fit_demos([cut[0], cut[1], cut[2][:, :1]], c[:3], basis=8, sample_period=0.01)
    with pytest.raises(ValueError, match=r"timestamps\[1\] has 3 entries, trajectories\[1\] \d+ rows"):
        mlcur.MlCur().fit_demos(cut[:2], c[:2], basis=8, timestamps=[stamps[0], stamps[1][:3]])
    with pytest.raises(ValueError, match="the list is empty"):
        mlcur.MlCur().fit_demos([], c[:0], basis=8, sample_period=0.01)


def test_predictions_equal_the_cli_bit_for_bit(tmp_path):
    traj, c = demos()
    path = tmp_path / "demos.npz"
    np.savez(path, trajectories=traj, contexts=c)
    model = tmp_path / "m.mlcur"
    cli("fit", "--demos", path, "-k", 2, "--n-eff", 15, "--basis", 8, "--sample-period", 0.01, "--out", model, "-q")
    est = mlcur.load(model)
    test_c = np.linspace(0.0, 1.0, 17).reshape(-1, 1)
    ctx = tmp_path / "test.npy"
    np.save(ctx, test_c)
    for flags, rule, seed in [([], "mode", 0), (["--peak"], "peak", 0), (["--sample", "--seed", 7], "sample", 7)]:
        out = tmp_path / f"{rule}.npz"
        cli("predict", "--model", model, "--contexts", ctx, *flags, "--out", out)
        z = np.load(out)
        if rule == "mode":
            assert same_bits(est.predict(test_c), z["weights"])
            assert same_bits(est.predict_component(test_c), z["component"])
            assert same_bits(est.predict_proba(test_c), z["gating"])
        elif rule == "peak":
            assert same_bits(est.predict_peak(test_c), z["weights"])
        else:
            w, comp = est.sample(test_c, random_state=7)
            assert same_bits(w, z["weights"]) and same_bits(comp, z["component"])
        traj_out = tmp_path / f"{rule}-traj.npz"
        cli("predict", "--model", model, "--contexts", ctx, *flags, "--trajectory", "--steps", 33,
            "--out", traj_out)
        z = np.load(traj_out)
        t = est.predict_trajectory(test_c, steps=33, rule=rule, random_state=seed)
        for name in ["positions", "velocities", "times", "weights", "component", "gating"]:
            assert same_bits(getattr(t, name), z[name]), (rule, name)
        assert t.positions.shape == (17, 33, 2)
    # The score is the CLI's mean test log-likelihood.
    test_w = est.predict(test_c) + 0.01
    test_set = tmp_path / "test-set.npz"
    np.savez(test_set, contexts=test_c, samples=test_w)
    import json

    report = json.loads(cli("eval", "--model", model, "--data", test_set, "--json").stdout)
    assert est.score(test_c, test_w) == report["mean_log_likelihood"]


def test_clone_round_trips_and_refits_to_the_same_bytes(sample_files):
    from sklearn.base import clone

    c, w, _ = sample_files
    est = mlcur.MlCur(n_components=3, n_eff="20%", n_init=4, init="mixed", random_state=5, tol=1e-5)
    twin = clone(est)
    assert twin.get_params() == est.get_params() and twin is not est
    assert not hasattr(twin, "model_")
    assert est.fit(c, w).to_bytes() == twin.fit(c, w).to_bytes()
    em = clone(mlcur.EM(n_components=2, gating_l2=0.01))
    assert em.get_params()["gating_l2"] == 0.01
    assert em.set_params(n_components=3).n_components == 3
    with pytest.raises(ValueError, match="invalid parameter 'n_eff' for EM"):
        em.set_params(n_eff=10)
    assert clone(mlcur.KNN(k=3)).k == 3
    # The fitted attributes scikit-learn users look for.
    assert isinstance(est.converged_, bool) and est.n_iter_ == len(est.trace_["objective"])
    assert est.trace_["effective_samples"].shape == (est.n_iter_, 3)
    assert est.curricula_.shape == (len(c), 3)


def test_fitted_estimators_pickle_and_predict_bit_for_bit(sample_files):
    import copy
    import pickle

    c, w, _ = sample_files
    fitted = [
        mlcur.MlCur(n_components=2, random_state=0).fit(c, w),
        mlcur.EM(n_components=2, random_state=0).fit(c, w),
        mlcur.MDN(n_components=2, epochs=10, random_state=0).fit(c, w),
        mlcur.Flow(epochs=10, random_state=0).fit(c, w),
        mlcur.KNN(k=3).fit(c, w),
    ]
    traj, dc = demos()
    fitted.append(mlcur.MlCur(n_components=2, random_state=0).fit_demos(traj, dc, basis=6, sample_period=0.01))
    for est in fitted:
        name = type(est).__name__
        for twin in (pickle.loads(pickle.dumps(est)), copy.deepcopy(est)):
            assert type(twin) is type(est) and twin.get_params() == est.get_params(), name
            x = dc[:7] if hasattr(est, "projection_rmse_") else c[:7]
            assert same_bits(twin.predict(x), est.predict(x)), name
            if hasattr(est, "to_bytes"):
                assert twin.to_bytes() == est.to_bytes(), name
            if hasattr(est, "trace_"):
                assert twin.n_iter_ == est.n_iter_ and twin.converged_ == est.converged_, name
            if hasattr(est, "projection_rmse_"):
                a, b = twin.predict_trajectory(x, steps=9), est.predict_trajectory(x, steps=9)
                assert same_bits(a.positions, b.positions) and twin.promp_ == est.promp_, name
    # An unfitted estimator pickles too, and stays unfitted.
    assert not hasattr(pickle.loads(pickle.dumps(mlcur.MlCur())), "model_")


def test_scikit_learn_model_selection_runs_the_estimators(sample_files):
    from sklearn.model_selection import GridSearchCV, KFold, cross_val_score

    c, w, _ = sample_files
    est = mlcur.EM(n_components=2, random_state=0)
    scores = cross_val_score(est, c, w, cv=3)
    # Plain 3-fold: each score is a fit on two folds scored on the third.
    by_hand = [
        mlcur.EM(n_components=2, random_state=0).fit(c[tr], w[tr]).score(c[te], w[te])
        for tr, te in KFold(3).split(c)
    ]
    assert np.array_equal(scores, by_hand)
    # Worker processes get pickled estimators and give the same scores.
    ml = mlcur.MlCur(n_components=2, random_state=0)
    assert np.array_equal(cross_val_score(ml, c, w, cv=3, n_jobs=2), cross_val_score(ml, c, w, cv=3))
    search = GridSearchCV(mlcur.EM(random_state=0), {"n_components": [1, 2]}, cv=3).fit(c, w)
    assert search.best_params_["n_components"] in (1, 2)
    assert search.best_estimator_.n_components_ == search.best_params_["n_components"]


def test_a_fit_warns_as_the_cli_summary_does(sample_files):
    import warnings

    c, w, _ = sample_files
    with pytest.warns(mlcur.ConvergenceWarning, match=r"MlCur did not converge in 2 iterations") as caught:
        est = mlcur.MlCur(n_components=2, max_iter=2, random_state=0).fit(c, w)
    assert not est.converged_
    # The warning points at the caller's line, not into the package.
    assert all(Path(r.filename).name == "test_mlcur.py" for r in caught), [r.filename for r in caught]
    with pytest.warns(mlcur.FitWarning, match="n_eff lowered") as caught:
        est = mlcur.MlCur(n_components=4, n_eff="40%", adjust_n_eff=True, random_state=0).fit(c, w)
    assert [str(r.message) for r in caught if r.category is mlcur.FitWarning] == est.warnings_
    # A fit that converges with nothing to report is silent.
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        est = mlcur.EM(n_components=2, random_state=0).fit(c, w)
    assert est.converged_ and est.warnings_ == []
    # tol 0 asks for every iteration, so running them all is no news.
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        est = mlcur.MlCur(n_components=2, max_iter=3, tol=0.0, random_state=0).fit(c, w)
    assert not est.converged_ and est.n_iter_ == 3


def test_the_gating_refit_has_the_cli_bytes_and_keeps_the_experts(sample_files, tmp_path):
    c, w, path = sample_files
    paper = mlcur.MlCur(n_components=2, random_state=1, gating="curricula").fit(c, w)
    refit = mlcur.MlCur(n_components=2, random_state=1, gating="responsibilities").fit(c, w)
    assert paper.report_["gating"] == "curricula" and refit.report_["gating"] == "responsibilities"
    cli_model = tmp_path / "refit.mlcur"
    cli("fit", "--samples", path, "-k", 2, "--seed", 1, "--gating", "responsibilities", "--out", cli_model, "-q")
    assert refit.to_bytes() == cli_model.read_bytes()
    assert refit.to_bytes() != paper.to_bytes()
    # Only the gating moved: where both pick the same component they predict the same bits.
    same = paper.predict_component(c) == refit.predict_component(c)
    assert same.any()
    assert same_bits(paper.predict(c)[same], refit.predict(c)[same])
    assert not np.array_equal(paper.predict_proba(c), refit.predict_proba(c))
    assert mlcur.MlCur(gating="responsibilities").get_params()["gating"] == "responsibilities"
    widened = mlcur.MlCur(n_components=2, random_state=1, gating="widened").fit(c, w)
    assert widened.report_["gating"] == "widened"
    cli("fit", "--samples", path, "-k", 2, "--seed", 1, "--gating", "widened", "--out", cli_model, "-q")
    assert widened.to_bytes() == cli_model.read_bytes()
    assert widened.to_bytes() not in (paper.to_bytes(), refit.to_bytes())
    # Widened is the default, as the CLI's.
    default = mlcur.MlCur(n_components=2, random_state=1).fit(c, w)
    assert default.get_params()["gating"] is None and default.report_["gating"] == "widened"
    assert default.to_bytes() == widened.to_bytes()
    with pytest.raises(ValueError, match="gating: 'bogus': give curricula, responsibilities or widened"):
        mlcur.MlCur(gating="bogus").fit(c, w)


def test_bad_inputs_raise_value_error_with_the_cli_message_and_leave_no_file(tmp_path):
    c, w = samples(n=100)
    cases = []
    nan = w.copy()
    nan[3, 1] = np.nan
    cases.append(("nan", c, nan, {}, "samples: row 3, column 1 is NaN (values must be finite)"))
    cases.append(("rows", c[:90], w, {}, "90 contexts but 100 samples"))
    cases.append(("overcommit", c, w, {"n_components": 12, "n_eff": 30}, "K x n_eff = 12 x 30 exceeds N = 100"))
    for name, cc, ww, params, says in cases:
        data = tmp_path / f"{name}.npz"
        np.savez(data, contexts=cc, samples=ww)
        out = tmp_path / f"{name}.mlcur"
        k = params.get("n_components", 2)
        extra = ["--n-eff", params["n_eff"]] if "n_eff" in params else []
        err = cli("fit", "--samples", data, "-k", k, *extra, "--out", out, ok=False).stderr
        assert says in err, err
        assert not out.exists()
        est = mlcur.MlCur(**params)
        with pytest.raises(ValueError) as info:
            est.fit(cc, ww)
        message = str(info.value)
        assert says in message, message
        # Past the file name the CLI prints the same message, up to its hints: Python has no
        # flags, so a hint names the estimator's parameters instead.
        assert "--" not in message, message
        assert message.split("arrays: ")[-1].split(" Use ")[0] in err, (message, err)
        if name == "overcommit":
            assert "(e.g. n_eff=" in message and "or adjust_n_eff=True" in message, message
            assert "(e.g. --n-eff " in err and "or --adjust-n-eff" in err, err
        with pytest.raises(ValueError, match="not fitted"):
            est.save(out)
        assert not out.exists()
    # A parameter outside its domain is named as the estimator spells it.
    for est, says in [
        (mlcur.MlCur(n_eff=0), "invalid parameter n_eff: must be at least 1 sample"),
        (mlcur.MlCur(n_components=0), "invalid parameter n_components: must be at least 1"),
        (mlcur.EM(max_iter=0), "invalid parameter max_iter: must be at least 1"),
        (mlcur.MDN(batch_size=0), "invalid parameter batch_size: must be at least 1"),
    ]:
        with pytest.raises(ValueError, match=f"^{says}$"):
            est.fit(c, w)
    # The memory limit a refusal names is the package's to set.
    mlcur.set_max_memory("1K")
    try:
        with pytest.raises(ValueError, match=r"memory limit is 1\.0 KiB \(raise it with mlcur\.set_max_memory\)$"):
            mlcur.MlCur(random_state=0).fit(c, w)
    finally:
        mlcur.set_max_memory(None)
    mlcur.MlCur(random_state=0, max_iter=2).fit(c, w)
    with pytest.raises(ValueError, match="invalid parameter max_memory: '8X' is not a size"):
        mlcur.set_max_memory("8X")
    with pytest.raises(ValueError, match="must be more than 0 bytes"):
        mlcur.set_max_memory(0)
    # Wrong shapes name the argument.
    with pytest.raises(ValueError, match=r"weights has shape \[100\], expected 2-D .*weights.reshape\(-1, 1\)"):
        mlcur.MlCur().fit(c, w[:, 0])
    with pytest.raises(ValueError, match="trajectories is 2-D: give lengths"):
        mlcur.MlCur().fit_demos(np.zeros((40, 2)), np.zeros((4, 1)))
    fitted = mlcur.MlCur(random_state=0).fit(c, w)
    with pytest.raises(ValueError, match="contexts have 3 columns, the model expects 2"):
        fitted.predict(np.zeros((5, 3)))
    with pytest.raises(ValueError, match="plain vectors, not ProMP weights"):
        fitted.predict_trajectory(c, steps=10)
    with pytest.raises(ValueError, match="rule 'best'"):
        fitted.predict_trajectory(c, rule="best")
    with pytest.raises(ValueError, match="scalar 'f16'"):
        fitted.save(tmp_path / "f16.mlcur", scalar="f16")
    assert not (tmp_path / "f16.mlcur").exists()
    with pytest.raises(OSError):
        fitted.save(tmp_path / "no-such-dir" / "m.mlcur")
    slim = mlcur.MlCur(random_state=0, covariance=False).fit(c, w)
    with pytest.raises(ValueError, match="no expert covariances"):
        slim.sample(c)


def test_knn_returns_the_nearest_training_sample(sample_files):
    c, w, _ = sample_files
    knn = mlcur.KNN(k=1).fit(c, w)
    assert same_bits(knn.predict(c[:10]), w[:10])
    with pytest.raises(ValueError):
        mlcur.KNN(k=0).fit(c, w)


def test_fits_release_the_gil():
    c, w = samples(n=4000)
    est = mlcur.MlCur(n_components=8, n_init=8, max_iter=200, tol=0.0, random_state=0)
    worker = threading.Thread(target=est.fit, args=(c, w))
    ticks = 0
    worker.start()
    started = time.perf_counter()
    while worker.is_alive():
        ticks += 1
    elapsed = time.perf_counter() - started
    worker.join()
    assert hasattr(est, "model_")
    # Holding the GIL through the fit would stop this loop until the fit returned.
    assert elapsed > 0.05, f"the fit took {elapsed:.3f} s: too short to tell"
    assert ticks > 1000, f"{ticks} loop turns in {elapsed:.3f} s"


def test_the_readme_quickstart_runs(tmp_path, monkeypatch):
    text = (ROOT / "README.md").read_text()
    block = text.split("## From Python", 1)[1].split("```python", 1)[1].split("```", 1)[0]
    assert len(block.strip().splitlines()) <= 10
    traj, c = demos(n=200, t=50)
    np.savez(tmp_path / "demos.npz", trajectories=traj, contexts=c)
    monkeypatch.chdir(tmp_path)
    scope = {}
    exec(compile(block, "README.md", "exec"), scope)
    assert scope["paths"].positions.shape == (5, 100, 2)
    back = mlcur.load(tmp_path / "task.mlcur")
    assert back.n_components_ == 12 and not back.model_.has_covariance
