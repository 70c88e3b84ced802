"""Python's overhead against the CLI on the same jobs, interleaved round by round.

    python mlcur-train/python/benches/overhead.py [--rounds 60] [--heavy-rounds 8] [--work DIR]

Jobs (each from the files to the written result, so both sides do the same work):
  fit planar     ML-Cur K = 2, defaults, on the planar reacher's 1,780 training samples
  fit panda      ML-Cur K = 12, n_eff 15, on the Panda task's 228 demonstrations (projection too)
  predict planar test set   the planar model's modes for its 200 test contexts
  predict        the planar model's modes for 200,000 contexts
  trajectories   the Panda model's trajectories, 100 states, for 5,000 contexts

A fit's CLI time is the command's own (`fit --json` reports it: reading, fitting, writing), a
prediction's the process's wall clock (`predict` has no timer; the process start is a few ms of
it); Python's is the calls' (the interpreter and the import are started once). Figures go to
BENCHMARKS.md with lscpu's model name.
"""

import argparse
import json
import os
import statistics
import subprocess
import time
from pathlib import Path

import numpy as np

import mlcur

ROOT = Path(__file__).resolve().parents[3]
RELEASE = ROOT / "target" / "release"


def wall(args):
    t = time.perf_counter()
    subprocess.run([str(a) for a in args], check=True, capture_output=True)
    return time.perf_counter() - t


def fit_seconds(args):
    """A `fit --json` run's own time (reading, fitting, writing: the process start left out)."""
    out = subprocess.run([str(a) for a in args] + ["--json"], check=True, capture_output=True, text=True)
    return json.loads(out.stdout)["seconds"]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--rounds", type=int, default=60, help="rounds of each job but the Panda fit")
    ap.add_argument("--heavy-rounds", type=int, default=8, help="rounds of the Panda fit")
    ap.add_argument("--work", default=str(ROOT / "out" / "bench-python"))
    ap.add_argument("--jobs", default="", help="comma-separated job names to run (default: all)")
    a = ap.parse_args()
    work = Path(a.work)
    work.mkdir(parents=True, exist_ok=True)
    cli, sim = RELEASE / "mlcur-train", RELEASE / "mlcur-sim"
    if not (work / "planar" / "train.npz").exists():
        subprocess.run([sim, "planar", "--out", work / "planar"], check=True, capture_output=True)
    if not (work / "panda" / "train-demos.npz").exists():
        subprocess.run([sim, "panda", "--out", work / "panda"], check=True, capture_output=True, cwd=ROOT)
    planar, demos = work / "planar" / "train.npz", work / "panda" / "train-demos.npz"
    rng = np.random.default_rng(0)
    z = np.load(planar)
    lo, hi = z["contexts"].min(axis=0), z["contexts"].max(axis=0)
    np.save(work / "many-planar.npy", rng.uniform(lo, hi, size=(200_000, 2)))
    d = np.load(demos)
    lo, hi = d["contexts"].min(axis=0), d["contexts"].max(axis=0)
    np.save(work / "many-panda.npy", rng.uniform(lo, hi, size=(5_000, 4)))
    pm, km = work / "planar-cli.mlcur", work / "panda-cli.mlcur"

    def cli_fit_planar():
        return fit_seconds([cli, "fit", "--samples", planar, "-k", 2, "--out", pm])

    def py_fit_planar():
        t = time.perf_counter()
        z = np.load(planar)
        mlcur.MlCur(n_components=2).fit(z["contexts"], z["samples"]).save(work / "planar-py.mlcur")
        return time.perf_counter() - t

    def cli_fit_panda():
        return fit_seconds([cli, "fit", "--demos", demos, "-k", 12, "--n-eff", 15, "--out", km])

    def py_fit_panda():
        t = time.perf_counter()
        d = np.load(demos)
        est = mlcur.MlCur(n_components=12, n_eff=15)
        est.fit_demos(d["trajectories"], d["contexts"], lengths=d["lengths"]).save(work / "panda-py.mlcur")
        return time.perf_counter() - t

    def cli_predict():
        return wall([cli, "predict", "--model", pm, "--contexts", work / "many-planar.npy", "--out", work / "p-cli.npy"])

    def py_predict():
        t = time.perf_counter()
        m = mlcur.load(pm)
        np.save(work / "p-py.npy", m.predict(np.load(work / "many-planar.npy")))
        return time.perf_counter() - t

    def cli_predict_test():
        return wall([cli, "predict", "--model", pm, "--contexts", work / "planar" / "test.npz", "--out", work / "q-cli.npy"])

    def py_predict_test():
        t = time.perf_counter()
        m = mlcur.load(pm)
        np.save(work / "q-py.npy", m.predict(np.load(work / "planar" / "test.npz")["contexts"]))
        return time.perf_counter() - t

    def cli_traj():
        return wall([cli, "predict", "--model", km, "--contexts", work / "many-panda.npy", "--trajectory",
                     "--steps", 100, "--duration", 1.5, "--out", work / "t-cli.npz"])

    def py_traj():
        t = time.perf_counter()
        m = mlcur.load(km)
        tr = m.predict_trajectory(np.load(work / "many-panda.npy"), steps=100, duration=1.5)
        np.savez(work / "t-py.npz", positions=tr.positions, velocities=tr.velocities, times=tr.times,
                 weights=tr.weights, component=tr.component, gating=tr.gating)
        return time.perf_counter() - t

    jobs = [("fit planar", cli_fit_planar, py_fit_planar), ("fit panda", cli_fit_panda, py_fit_panda),
            ("predict planar test set", cli_predict_test, py_predict_test),
            ("predict", cli_predict, py_predict), ("trajectories", cli_traj, py_traj)]
    if a.jobs:
        keep = a.jobs.split(",")
        jobs = [j for j in jobs if j[0] in keep]
    times = {name: ([], []) for name, _, _ in jobs}
    # Job by job (a job's memory left behind would otherwise slow the next job's Python side),
    # the CLI and Python alternating within each job.
    for name, c, p in jobs:
        for r in range(a.heavy_rounds if name == "fit panda" else a.rounds):
            # Alternate which goes first, so neither always meets a warm cache.
            first, second = (c, p) if r % 2 == 0 else (p, c)
            t1, t2 = first(), second()
            tc, tp = (t1, t2) if r % 2 == 0 else (t2, t1)
            times[name][0].append(tc)
            times[name][1].append(tp)
    for py, cli_out in [("planar-py.mlcur", pm), ("panda-py.mlcur", km)]:
        if (work / py).exists():
            assert (work / py).read_bytes() == cli_out.read_bytes()
    if (work / "p-py.npy").exists():
        assert np.load(work / "p-py.npy").tobytes() == np.load(work / "p-cli.npy").tobytes()
    model = subprocess.run(["lscpu"], capture_output=True, text=True).stdout
    name = next((l.split(":", 1)[1].strip() for l in model.splitlines() if l.startswith("Model name")), "?")
    print(f"{name}, {os.cpu_count()} CPUs, {a.rounds} interleaved rounds ({a.heavy_rounds} of the Panda fit), medians")
    print("| job | CLI | Python | Python / CLI |")
    print("|---|---|---|---|")
    result = {}
    for name, _, _ in jobs:
        c, p = statistics.median(times[name][0]), statistics.median(times[name][1])
        result[name] = {"cli_s": c, "python_s": p}
        print(f"| {name} | {c * 1e3:.1f} ms | {p * 1e3:.1f} ms | {p / c:.3f} |")
    (work / "overhead.json").write_text(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
