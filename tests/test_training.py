"""The training/ scripts (train.py, evaluate.py, reproduce_paper.py, make_suites.py),
``ddmr_env.evaluate`` and ``SuiteEnv``, and the shipped policy training/models/ppo_gains.

The scripts are stand-alone files (no package): they are loaded with importlib and
driven through their ``main(argv)``; make_suites.py runs as a subprocess.
"""

from __future__ import annotations

import csv
import filecmp
import importlib.util
import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import ddmr_env
from conftest import INNER_CONTROLLERS, ROOT, assert_bitwise_equal, parse_table
from ddmr_env import DDMRFaultEnv, Scenario, SuiteEnv, _core, load_suite
from ddmr_env.evaluation import METRICS

TRAINING = ROOT / "training"
SHIPPED_MODEL = TRAINING / "models" / "ppo_gains"
EXPORTED_FILES = ("model.zip", "vecnormalize.pkl", "config.json", "provenance.txt")
#: evaluate.py's time-series figures (the key policies; "others": the rest) plus the metrics bar chart.
EVAL_FIGURES = ("metrics", "trajectories", "errors", "torques", "gains", "velocities", "others")
PAPER_FIGURES = {
    "fig5": "fig5_trajectory.png",
    "fig6": "fig6_linear_velocity.png",
    "fig7": "fig7_angular_velocity.png",
    "fig8": "fig8_torques.png",
    "fig9": "fig9_errors.png",
    "fig10": "fig10_rms_error.png",
    "fig11": "fig11_gains.png",
}

# Small PPO run: 2 envs x 256 steps = 512 env steps per rollout.
NUM_ENVS, N_STEPS = 2, 256
ROLLOUT = NUM_ENVS * N_STEPS
FIRST_STEPS, RESUMED_STEPS = 1024, 2048


def load_script(name: str):
    """training/<name>.py as a module (registered in sys.modules: dataclasses, typing
    and inspect look the module up there)."""
    modname = f"_ddmr_training_{name}"
    if modname in sys.modules:
        return sys.modules[modname]
    spec = importlib.util.spec_from_file_location(modname, TRAINING / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[modname] = mod
    try:
        spec.loader.exec_module(mod)
    except BaseException:
        del sys.modules[modname]
        raise
    return mod


def assert_png(path) -> None:
    """A real, non-blank PNG: > 1 kB, decodable by PIL, a sensible size, not one colour."""
    from PIL import Image

    p = Path(path)
    assert p.is_file(), f"missing figure {p}"
    assert p.stat().st_size > 1024, f"{p} is only {p.stat().st_size} bytes"
    with Image.open(p) as im:
        assert im.format == "PNG", f"{p}: format {im.format}"
        im.load()
        w, h = im.size
        assert w >= 200 and h >= 200, f"{p}: {w}x{h} px"
        lo, hi = im.convert("L").getextrema()
        assert lo < hi, f"{p} is a single flat colour"


def strict_json(path):
    """json.load that rejects NaN/Infinity (results.json promises strict JSON)."""

    def bad(c):
        raise ValueError(f"{path}: non-standard JSON constant {c}")

    with open(path) as f:
        return json.load(f, parse_constant=bad)


def eval_means(scores_json) -> dict:
    """{step: mean validation score} of a run's eval/scores.json."""
    d = json.loads(Path(scores_json).read_text())
    return {e["step"]: e["mean_score"] for e in d["evaluations"]}


def metrics_of(e: dict, keys=tuple(METRICS) + ("diverged", "duration")) -> dict:
    return {k: e[k] for k in keys}


# =====================================================================================
# train.py: train -> checkpoint -> export -> resume -> evaluate.py
# =====================================================================================


@pytest.fixture(scope="module")
def first_run(tmp_path_factory):
    """A fresh 1024-step PPO run exported to `export`; everything the later tests compare
    against is snapshotted here, before the resume touches the run directory."""
    from stable_baselines3 import PPO

    train = load_script("train")
    base = tmp_path_factory.mktemp("train")
    export_dir = base / "export"
    argv = [
        "--total-timesteps",
        str(FIRST_STEPS),
        "--num-envs",
        str(NUM_ENVS),
        "--n-steps",
        str(N_STEPS),
        "--batch-size",
        "64",
        "--n-epochs",
        "1",
        "--eval-freq",
        "512",
        "--checkpoint-freq",
        "512",
        "--runs-dir",
        str(base / "runs"),
        "--run-name",
        "r",
        "--progress-bar",
        "false",
        "--num-threads",
        "1",
        "--export",
        str(export_dir),
    ]
    run_dir = train.main(argv)
    run = Path(run_dir)
    snap = base / "snapshot"
    shutil.copytree(run, snap / "run")
    shutil.copytree(export_dir, snap / "export")
    return {
        "argv": argv,
        "run_dir": run_dir,
        "export": export_dir,
        "snapshot": snap,
        "files": sorted(str(p.relative_to(run)) for p in run.rglob("*") if p.is_file()),
        "model_steps": PPO.load(run / "model.zip", device="cpu").num_timesteps,
        "evals": eval_means(run / "eval" / "scores.json"),
    }


@pytest.fixture(scope="module")
def resumed_run(first_run, tmp_path_factory):
    """`--resume` of the first run to 2048 steps (with a new `--export`), recording what
    train.py loads and every validation evaluation of the resumed run."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    train = load_script("train")
    loads, vn_loads, evals = [], [], []
    orig_load, orig_vn_load = PPO.load, VecNormalize.load

    def recording_load(cls, path, *a, **k):
        model = orig_load(path, *a, **k)
        loads.append((str(path), model.num_timesteps))
        return model

    def recording_vn_load(path, venv):
        vn_loads.append(str(path))
        return orig_vn_load(path, venv)

    class RecordingScoreCallback(train.ValidationScoreCallback):
        def evaluate_and_select(self) -> bool:
            new_best = super().evaluate_and_select()
            evals.append((self.num_timesteps, self.history.evaluations[-1]["mean_score"], new_best))
            return new_best

    export_dir = tmp_path_factory.mktemp("resume") / "export"
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(PPO, "load", classmethod(recording_load))
        mp.setattr(VecNormalize, "load", staticmethod(recording_vn_load))
        mp.setattr(train, "ValidationScoreCallback", RecordingScoreCallback)  # train.py's own (module-level) import
        run_dir = train.main(
            [
                "--resume",
                first_run["run_dir"],
                "--total-timesteps",
                str(RESUMED_STEPS),
                "--progress-bar",
                "false",
                "--export",
                str(export_dir),
            ]
        )
    final = PPO.load(Path(run_dir) / "model.zip", device="cpu")
    return {
        "run_dir": run_dir,
        "loads": loads,
        "vn_loads": vn_loads,
        "evals": evals,
        "export": export_dir,
        "final_steps": final.num_timesteps,
    }


@pytest.mark.slow  # train.py end to end (the first_run / resumed_run fixtures)
def test_train_writes_config_checkpoints_and_final_model(first_run):
    import stable_baselines3 as sb3

    files = set(first_run["files"])
    want = {
        "config.json",
        "model.zip",
        "vecnormalize.pkl",
        "best/best_model.zip",
        "best/vecnormalize.pkl",
        "eval/scores.json",
    }
    for n in (512, 1024):
        want |= {f"checkpoints/model_{n}_steps.zip", f"checkpoints/model_vecnormalize_{n}_steps.pkl"}
    assert want <= files, f"missing from the run directory: {sorted(want - files)}"
    assert not [f for f in files if "replay_buffer" in f], "PPO has no replay buffer to checkpoint"
    assert first_run["model_steps"] == FIRST_STEPS
    # every checkpoint holds the model at the step count in its name
    snap = first_run["snapshot"] / "run"
    for n in (512, 1024):
        assert sb3.PPO.load(snap / "checkpoints" / f"model_{n}_steps.zip", device="cpu").num_timesteps == n
    assert sorted(first_run["evals"]) == [512, 1024]

    cfg = json.loads((snap / "config.json").read_text())
    args = cfg["args"]
    assert (
        args["total_timesteps"],
        args["num_envs"],
        args["n_steps"],
        args["batch_size"],
        args["n_epochs"],
        args["eval_freq"],
        args["checkpoint_freq"],
        args["algo"],
        args["resume"],
    ) == (FIRST_STEPS, NUM_ENVS, N_STEPS, 64, 1, 512, 512, "ppo", None)
    assert cfg["algo"] == "ppo"
    assert cfg["env_kwargs"] == {
        "action_mode": "gains",
        "inner_controller": "asmc",
        "episode_seconds": 20.0,
        "control_period": 0.05,
        "obs_history": 0,
        "observe_fault": False,
        "reward_mode": "shaped",
    }
    assert cfg["ddmr_env"] == ddmr_env.__version__


@pytest.mark.slow  # train.py end to end (the first_run / resumed_run fixtures)
def test_export_copies_best_model_stats_config_and_provenance(first_run):
    exp, run = first_run["snapshot"] / "export", first_run["snapshot"] / "run"
    assert sorted(p.name for p in exp.iterdir()) == sorted(EXPORTED_FILES)
    for f in EXPORTED_FILES:
        assert (exp / f).stat().st_size > 0, f"exported {f} is empty"
    # the best validation model, with the statistics saved next to it, and the config
    assert filecmp.cmp(exp / "model.zip", run / "best" / "best_model.zip", shallow=False)
    assert filecmp.cmp(exp / "vecnormalize.pkl", run / "best" / "vecnormalize.pkl", shallow=False)
    assert filecmp.cmp(exp / "config.json", run / "config.json", shallow=False)
    prov = (exp / "provenance.txt").read_text().splitlines()
    assert prov[0].startswith("command: python training/train.py ") and "--export" in prov[0]
    assert f"run directory: {first_run['run_dir']}" in prov
    assert "model: best/best_model.zip" in prov
    hist = [line for line in prov if line.startswith("validation mean score by step (20 entries of validation): ")]
    assert len(hist) == 1
    steps = [int(x.split(":")[0]) for x in hist[0].split("): ", 1)[1].split(", ")]
    assert steps == sorted(first_run["evals"])
    best_step = min(first_run["evals"], key=lambda t: (first_run["evals"][t], t))
    assert f"best validation checkpoint: step {best_step}, mean score {first_run['evals'][best_step]:.4f}" in prov

    # ... and the export is usable as is by evaluate.py's loader
    ev = load_script("evaluate")
    spec = ev.load_model(str(exp), ev.parse_args([]))
    assert spec.obs_transform is not None, "vecnormalize.pkl of the export was not picked up"
    assert spec.env_kwargs == json.loads((exp / "config.json").read_text())["env_kwargs"]
    assert spec.policy.num_timesteps in first_run["evals"]


@pytest.mark.slow  # train.py end to end (the first_run / resumed_run fixtures)
def test_resume_continues_from_last_checkpoint(first_run, resumed_run):
    import stable_baselines3 as sb3

    run = Path(resumed_run["run_dir"])
    assert str(run) == first_run["run_dir"]
    # it loaded the last checkpoint (model and matching normalisation statistics) ...
    assert len(resumed_run["loads"]) == 1, resumed_run["loads"]
    path, steps = resumed_run["loads"][0]
    assert Path(path) == run / "checkpoints" / f"model_{FIRST_STEPS}_steps.zip"
    assert steps == FIRST_STEPS
    assert [Path(p) for p in resumed_run["vn_loads"]] == [
        run / "checkpoints" / f"model_vecnormalize_{FIRST_STEPS}_steps.pkl"
    ]
    # ... trained on to the new total, not past it by more than one rollout
    assert RESUMED_STEPS <= resumed_run["final_steps"] < RESUMED_STEPS + ROLLOUT
    # ... checkpointing beyond the interruption, at the right step counts
    ck = run / "checkpoints"
    for n in range(FIRST_STEPS + ROLLOUT, RESUMED_STEPS + 1, ROLLOUT):
        assert (ck / f"model_{n}_steps.zip").is_file(), f"no checkpoint at {n} steps after resuming"
        assert (ck / f"model_vecnormalize_{n}_steps.pkl").is_file()
        assert sb3.PPO.load(ck / f"model_{n}_steps.zip", device="cpu").num_timesteps == n
    # the checkpoints from before the interruption are untouched
    old = first_run["snapshot"] / "run" / "checkpoints"
    for f in old.iterdir():
        assert filecmp.cmp(f, ck / f.name, shallow=False), f"{f.name} changed on resume"
    # the evaluations after the resume happened at steps past the checkpoint
    assert [t for t, _, _ in resumed_run["evals"]] == list(range(FIRST_STEPS + ROLLOUT, RESUMED_STEPS + 1, ROLLOUT))
    cfg = json.loads((run / "config.json").read_text())
    assert cfg["args"]["total_timesteps"] == RESUMED_STEPS and cfg["args"]["resume"] == str(run)


@pytest.mark.slow  # train.py end to end (the first_run / resumed_run fixtures)
def test_resume_keeps_the_validation_history(first_run, resumed_run):
    """eval/scores.json (and the provenance built from it) must still hold the
    evaluations from before the interruption."""
    after = eval_means(Path(resumed_run["run_dir"]) / "eval" / "scores.json")
    assert sorted(after) == list(range(512, RESUMED_STEPS + 1, 512)), (
        f"scores.json after --resume covers steps {sorted(after)}; before it covered {sorted(first_run['evals'])}"
    )
    for t, r in first_run["evals"].items():
        assert after[t] == r


@pytest.mark.slow  # train.py end to end (the first_run / resumed_run fixtures)
def test_resume_does_not_replace_best_model_with_a_worse_one(first_run, resumed_run):
    """best/ is the lowest-scoring validation model of the run: after a resume a new
    "best" must beat the best evaluation from before the interruption."""
    best_before = min(first_run["evals"].values())
    spurious = [(t, r) for t, r, new_best in resumed_run["evals"] if new_best and r >= best_before]
    assert not spurious, (
        f"after --resume, best/ was replaced by models scoring {spurious} on validation, "
        f"no better than the pre-interruption best {best_before:.4f}"
    )


@pytest.mark.slow  # train.py end to end (the first_run / resumed_run fixtures)
def test_best_model_is_the_lowest_validation_score_as_evaluate_scores_it(resumed_run):
    """best/ holds the evaluation with the lowest mean score of eval/scores.json, and that
    score is exactly what training/evaluate.py (the leaderboard's evaluation) gives the
    saved best model with its saved statistics on the same entries."""
    run = Path(resumed_run["run_dir"])
    rec = json.loads((run / "eval" / "scores.json").read_text())
    best = min(rec["evaluations"], key=lambda e: (e["mean_score"], e["step"]))
    assert rec["best"] == {"step": best["step"], "mean_score": best["mean_score"]}
    assert [e["step"] for e in rec["evaluations"] if e["new_best"]][-1] == best["step"]
    ev = load_script("evaluate")
    spec = ev.load_model(str(run / "best" / "best_model.zip"), ev.parse_args([]))
    assert spec.policy.num_timesteps == best["step"]
    got = ddmr_env.evaluate(
        spec.policy, "validation", progress=False, obs_transform=spec.obs_transform, **spec.env_kwargs
    )
    assert [e["name"] for e in got["episodes"]] == rec["entries"]
    assert [e["score"] for e in got["episodes"]] == best["scores"]
    assert got["aggregate"]["score"]["mean"] == best["mean_score"]


@pytest.mark.slow  # train.py end to end (the first_run / resumed_run fixtures)
def test_resume_exports_where_the_command_line_says(first_run, resumed_run):
    """`--resume RUN --export DIR` exports to DIR, and leaves the first run's export alone."""
    exp = Path(resumed_run["export"])
    missing = [f for f in EXPORTED_FILES if not (exp / f).is_file()]
    assert not missing, f"--export {exp} given with --resume: missing {missing}"
    old = first_run["snapshot"] / "export"
    changed = [f for f in EXPORTED_FILES if not filecmp.cmp(old / f, Path(first_run["export"]) / f, shallow=False)]
    assert not changed, f"--resume rewrote the first run's export {first_run['export']}: {changed}"


@pytest.mark.slow  # train.py end to end (the first_run / resumed_run fixtures)
def test_evaluate_loader_pairs_a_checkpoint_with_its_own_statistics(resumed_run):
    import pickle

    ev = load_script("evaluate")
    ck = Path(resumed_run["run_dir"]) / "checkpoints"
    n = FIRST_STEPS + ROLLOUT
    spec = ev.load_model(str(ck / f"model_{n}_steps.zip"), ev.parse_args([]))
    assert spec.policy.num_timesteps == n
    with open(ck / f"model_vecnormalize_{n}_steps.pkl", "rb") as f:
        want = pickle.load(f).obs_rms
    got = spec.obs_transform.__self__.obs_rms
    assert got.count == want.count
    np.testing.assert_array_equal(got.mean, want.mean)
    np.testing.assert_array_equal(got.var, want.var)
    # env kwargs from the run's config.json one level up
    assert spec.env_kwargs["inner_controller"] == "asmc" and spec.env_kwargs["action_mode"] == "gains"


@pytest.fixture(scope="module")
def evaluated(resumed_run, tmp_path_factory):
    ev = load_script("evaluate")
    out = tmp_path_factory.mktemp("evaluate")
    model = os.path.join(resumed_run["run_dir"], "model.zip")
    outputs = ev.main(["--models", model, "--suites", "paper", "--controllers", "asmc", "--out", str(out)])
    return {"out": out, "outputs": outputs, "model": model}


@pytest.mark.slow  # train.py end to end (the first_run / resumed_run fixtures)
def test_evaluate_script_writes_tables_csv_json_report_and_figures(evaluated):
    out, outputs = evaluated["out"], evaluated["outputs"]
    d = out / "paper"
    labels = ["r", "fixed / ASMC", "tuned / ASMC", "nn_tuner / ASMC", "nn_tuner_tuned / ASMC"]
    assert Path(outputs["paper"]["table"]) == d / "table.md"

    table = (d / "table.md").read_text()
    rows = [line for line in table.splitlines() if line.startswith("| ") and not line.startswith("| policy")]
    assert [r.split("|")[1].strip() for r in rows] == labels, table
    assert all(r.rstrip().endswith("0/1 |") for r in rows), "no policy should diverge on the paper scenario"

    with open(d / "episodes.csv", newline="") as f:
        episodes = list(csv.DictReader(f))
    assert [e["policy"] for e in episodes] == labels
    assert {e["name"] for e in episodes} == {"paper"} and {e["seed"] for e in episodes} == {"0"}
    assert [e["gain_source"] for e in episodes] == ["agent", "fixed", "tuned", "nn_tuner", "nn_tuner_tuned"]

    res = strict_json(d / "results.json")
    assert list(res["policies"]) == labels and res["suite"] == "paper"
    # the numbers are ddmr_env.evaluate's, exactly (JSON round-trips floats)
    for gs in ("fixed", "tuned", "nn_tuner", "nn_tuner_tuned"):
        label = f"{gs} / ASMC"
        want = ddmr_env.evaluate(gs, "paper", progress=False, inner_controller="asmc")["episodes"][0]
        got = res["policies"][label]["episodes"][0]
        assert metrics_of(got) == metrics_of(want), label
    ev = load_script("evaluate")
    spec = ev.load_model(evaluated["model"], ev.parse_args([]))
    want = ddmr_env.evaluate(spec.policy, "paper", progress=False, obs_transform=spec.obs_transform, **spec.env_kwargs)[
        "episodes"
    ][0]
    assert metrics_of(res["policies"]["r"]["episodes"][0]) == metrics_of(want)
    assert float(episodes[0]["rmse_position"]) == want["rmse_position"]

    figs = outputs["paper"]["figures"]
    assert sorted(figs) == sorted(EVAL_FIGURES)
    for name in EVAL_FIGURES:
        assert Path(figs[name]) == d / f"{name}.png"
        assert_png(figs[name])

    report = (out / "report.md").read_text()
    for ref in ("tuned / ASMC", "nn_tuner_tuned / ASMC", "fixed / ASMC"):
        assert f"**r vs {ref} on `paper`:**" in report
    for name in EVAL_FIGURES:
        assert f"(paper/{name}.png)" in report, f"report.md does not embed {name}.png"
    assert (out / "summary.md").read_text().count("| nn_tuner / ASMC |") == 1


# =====================================================================================
# ddmr_env.evaluate
# =====================================================================================


def _obs_policy(obs):
    """A deterministic, observation-dependent gains policy."""
    return np.tanh(np.asarray(obs[:3], np.float64) * 0.7 - 0.1)


@pytest.mark.parametrize("policy", ["nn_tuner", _obs_policy], ids=["nn_tuner", "callable"])
def test_evaluate_is_deterministic(policy):
    a = ddmr_env.evaluate(policy, "validation", progress=False)
    b = ddmr_env.evaluate(policy, "validation", progress=False)
    assert len(a["episodes"]) == len(load_suite("validation")) == 20
    assert_bitwise_equal(a["episodes"], b["episodes"])
    assert_bitwise_equal(a["aggregate"], b["aggregate"])
    # recording the traces does not change a number
    c = ddmr_env.evaluate(policy, "validation", progress=False, record=True)
    assert_bitwise_equal(a["episodes"], c["episodes"])
    assert len(c["traces"]) == 20


def test_evaluate_script_takes_every_core_loop_and_skips_tuned_baselines_it_has_no_gains_for(monkeypatch, capsys):
    """training/evaluate.py's default --controllers are the core's loops; a tuned
    baseline of a loop without shipped tuned gains is reported and skipped, not a crash."""
    ev = load_script("evaluate")
    assert ev.Args().controllers == list(_core.INNER_CONTROLLERS)
    shipped = ev.load_tuned()
    without_pid = dict(shipped, controllers={k: v for k, v in shipped["controllers"].items() if k != "pid"})
    monkeypatch.setattr(ev, "load_tuned", lambda: without_pid)
    specs = ev.build_policies(ev.Args(controllers=["asmc", "pid"], baselines=["fixed", "tuned"]))
    assert [s.label for s in specs] == ["fixed / ASMC", "tuned / ASMC", "fixed / PID"]
    err = capsys.readouterr().err
    assert "no tuned gains for 'pid'" in err and "tune_baselines.py --controllers pid" in err


def test_zero_action_agent_equals_fixed_gains():
    """a = 0 gives K = K0 · 10^0 = K0 exactly, and a constant zero action has no
    smoothness penalty (the previous action starts at 0), so every metric — RMSEs,
    effort, chattering, the return, the divergence time — equals the fixed baseline's.
    Checked on `validation` (ASMC) and on the `test` episodes where SMC diverges."""
    zero = lambda obs: np.zeros(3)  # noqa: E731
    a = ddmr_env.evaluate(zero, "validation", progress=False)
    b = ddmr_env.evaluate("fixed", "validation", progress=False)
    for x, y in zip(a["episodes"], b["episodes"]):
        assert_bitwise_equal(metrics_of(x), metrics_of(y), x["name"])
    assert_bitwise_equal(a["aggregate"], b["aggregate"])
    # not vacuous: an agent that moves the gains does differ
    moved = ddmr_env.evaluate(_obs_policy, "validation", progress=False)
    assert moved["episodes"][0]["rmse_position"] != b["episodes"][0]["rmse_position"]

    smc_fixed = ddmr_env.evaluate("fixed", "test", progress=False, inner_controller="smc")
    diverging = [load_suite("test")[i] for i, e in enumerate(smc_fixed["episodes"]) if e["diverged"]]
    assert diverging, "expected some SMC/fixed divergences on `test`"
    a = ddmr_env.evaluate(zero, diverging, progress=False, inner_controller="smc")
    b = ddmr_env.evaluate("fixed", diverging, progress=False, inner_controller="smc")
    for x, y in zip(a["episodes"], b["episodes"]):
        assert x["diverged"] is True
        assert_bitwise_equal(metrics_of(x), metrics_of(y), x["name"])


def test_baseline_steps_count_the_control_steps_actually_run():
    """`steps` of an episode (episodes.csv's column) is the number of control steps run;
    a baseline episode that diverges stops early like any other."""
    smc_fixed = ddmr_env.evaluate("fixed", "test", progress=False, inner_controller="smc")
    diverging = [load_suite("test")[i] for i, e in enumerate(smc_fixed["episodes"]) if e["diverged"]]
    assert diverging
    fast = ddmr_env.evaluate("fixed", diverging, progress=False, inner_controller="smc")
    stepped = ddmr_env.evaluate("fixed", diverging, progress=False, inner_controller="smc", record=True)
    bad = []
    for f, s, tr in zip(fast["episodes"], stepped["episodes"], stepped["traces"]):
        assert s["steps"] == len(tr["t"]) - 1 < 400
        assert math.ceil(s["duration"] / 0.05 - 1e-9) == s["steps"]
        if f["steps"] != s["steps"]:
            bad.append((f["name"], f["duration"], f["steps"], s["steps"]))
    assert not bad, f"(episode, duration [s], steps reported, steps run) of diverged baseline episodes: {bad}"


@pytest.mark.slow  # paper_reference builds and runs examples/paper.rs (about 2 min)
@pytest.mark.parametrize("gain_source", ["fixed", "nn_tuner"])
@pytest.mark.parametrize("controller", INNER_CONTROLLERS)
def test_evaluate_paper_suite_matches_rust_example(paper_reference, paper_seed, controller, gain_source):
    """ddmr_env.evaluate(<baseline>, "paper") reproduces examples/paper.rs's T = 20 s rows
    to the printed digits; the fixture ran the example with core_seed_for(paper_seed),
    the core seed that the paper suite entry's reset seed derives."""
    (entry,) = load_suite("paper")
    assert entry["seed"] == paper_seed, "the paper reference must be run with the suite entry's seed"
    rows, _, _ = paper_reference
    row = rows[(controller, gain_source, 20.0)]
    m = ddmr_env.evaluate(gain_source, "paper", progress=False, inner_controller=controller)["episodes"][0]
    got = {
        "rmse_x": f"{m['rmse_x']:.4f}",
        "rmse_y": f"{m['rmse_y']:.4f}",
        "post_fault_rmse": f"{m['post_fault_rmse']:.4f}",
        "effort": f"{m['effort']:.2f}",
        "chattering": f"{m['chattering']:.2f}",
    }
    assert got == {k: row[k] for k in got}
    assert m["diverged"] is False and row["diverged"] is False
    assert m["steps"] == 400 and m["duration"] == 20.0


# =====================================================================================
# the shipped policy
# =====================================================================================


def test_shipped_policy_beats_nn_tuner_on_paper():
    ev = load_script("evaluate")
    spec = ev.load_model(str(SHIPPED_MODEL), ev.parse_args([]))
    assert spec.kind == "model" and spec.gain_source == "agent"
    assert spec.obs_transform is not None, "the shipped vecnormalize.pkl was not loaded"
    assert spec.env_kwargs["action_mode"] == "gains"
    ctrl = spec.env_kwargs.get("inner_controller", "asmc")
    model = ddmr_env.evaluate(
        spec.policy, "paper", progress=False, obs_transform=spec.obs_transform, **spec.env_kwargs
    )["episodes"][0]
    nn = ddmr_env.evaluate("nn_tuner", "paper", progress=False, inner_controller=ctrl)["episodes"][0]
    assert not model["diverged"]
    assert model["rmse_position"] < nn["rmse_position"], (
        f"shipped policy position RMSE {model['rmse_position']:.4f} m vs NN tuner ({ctrl}) "
        f"{nn['rmse_position']:.4f} m on the paper scenario"
    )


# =====================================================================================
# reproduce_paper.py
# =====================================================================================


@pytest.fixture(scope="module")
def reproduced(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    result = load_script("reproduce_paper").main(["--out", str(out), "--adaptation-suites", "validation"])
    return out, result


def test_reproduce_paper_writes_the_claims(reproduced):
    """claims.md: the claims table (every claim × reading × gain source), Table 3 under
    wheel feedback, the PID analysis and the paired ASMC-SMC comparison."""
    out, result = reproduced
    assert Path(result["claims"]) == out / "claims.md"
    text = (out / "claims.md").read_text()
    from ddmr_env import claims

    header = next(line for line in text.splitlines() if line.startswith("| claim |"))
    for reading in claims.READINGS:
        for g in claims.GAIN_SOURCES:
            assert f"{reading} / {g}" in header
    for claim in claims.CLAIMS:
        row = next(line for line in text.splitlines() if line.startswith(f"| {claims.CLAIM_TEXT[claim]} |"))
        verdicts = [c.strip().split(":")[0] for c in row.strip("|").split("|")[1:]]
        assert len(verdicts) == 6 and set(verdicts) <= {"**holds**", "fails", "n/a"}, row
    assert len(result["cells"]) == len(claims.READINGS) * len(claims.GAIN_SOURCES)
    assert '## Table 3 under `velocity_feedback = "wheels"`' in text
    assert "## Why the PID diverges under `paper_torque_loe` with K0" in text
    assert "| `validation` |" in text and "ASMC better in" in text


def test_reproduce_paper_writes_table_and_figures(reproduced):
    out, result = reproduced
    assert Path(result["table"]) == out / "table.md"
    text = (out / "table.md").read_text()
    rows = parse_table(text)
    want = {(c, g, T) for c in INNER_CONTROLLERS for g in ("fixed", "nn_tuner") for T in (15.0, 20.0)}
    assert set(rows) == want and len(rows) == 12, text
    assert len(result["rows"]) == 12
    assert not any(r["diverged"] for r in rows.values())
    assert "bitwise: yes" in text, "the 10 ms figure episodes must reproduce the table's metrics"
    assert {k: Path(v).name for k, v in result["figures"].items()} == PAPER_FIGURES
    for name in PAPER_FIGURES.values():
        assert_png(out / name)
    with open(out / "traces_T20.csv", newline="") as f:
        n = sum(1 for _ in csv.DictReader(f))
    assert n == 3 * 2001


@pytest.mark.slow  # paper_reference builds and runs examples/paper.rs (about 2 min)
def test_reproduce_paper_table_matches_rust_example(reproduced, paper_reference):
    out, _ = reproduced
    ours = parse_table((out / "table.md").read_text())
    rust, _, _ = paper_reference
    diff = {k: (ours[k], rust[k]) for k in rust if ours.get(k) != rust[k]}
    assert not diff, f"reproduce_paper.py (seed 0) vs cargo example (core seed of reset(seed=0)): {diff}"


# =====================================================================================
# make_suites.py and SuiteEnv
# =====================================================================================


def _run_make_suites(script, *args):
    return subprocess.run([sys.executable, str(script), *args], capture_output=True, text=True, timeout=120, cwd=ROOT)


def test_make_suites_check_passes_on_shipped_suites():
    proc = _run_make_suites(TRAINING / "make_suites.py", "--check")
    assert proc.returncode == 0, f"make_suites.py --check failed:\n{proc.stdout}\n{proc.stderr}"


def test_make_suites_check_detects_a_tampered_suite(tmp_path):
    """--check compares with the files (it is not a no-op): a copy of the script beside a
    copy of the suites passes, and fails once one entry is altered."""
    (tmp_path / "training").mkdir()
    script = tmp_path / "training" / "make_suites.py"
    shutil.copy(TRAINING / "make_suites.py", script)
    shutil.copytree(ROOT / "ddmr_env" / "suites", tmp_path / "ddmr_env" / "suites")
    proc = _run_make_suites(script, "--check")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    path = tmp_path / "ddmr_env" / "suites" / "validation.json"
    entries = json.loads(path.read_text())
    entries[3]["scenario"]["fault"] = None if entries[3]["scenario"].get("fault") else entries[0]["scenario"]["fault"]
    path.write_text(json.dumps(entries, indent=1) + "\n")
    proc = _run_make_suites(script, "--check")
    assert proc.returncode == 1
    assert "validation.json differs" in proc.stdout and "test.json" not in proc.stdout


def test_suite_env_cycles_through_suite_in_order_with_seeds():
    entries = load_suite("validation")
    env = SuiteEnv("validation")
    ref = DDMRFaultEnv(scenario="paper")
    n = len(entries)
    for i in range(n + 2):  # wraps around to the first entries again
        e = entries[i % n]
        obs, info = env.reset(seed=1234)  # the suite's seed wins
        assert env.unwrapped.np_random_seed == e["seed"], f"reset {i}"
        assert env.unwrapped.scenario == Scenario.from_dict(e["scenario"]), f"reset {i}: wrong scenario"
        want_obs, want_info = ref.reset(seed=e["seed"], options={"scenario": Scenario.from_dict(e["scenario"])})
        assert_bitwise_equal(obs, want_obs, f"reset {i} obs")
        assert_bitwise_equal(info, want_info, f"reset {i} info")
        if i < 2:  # the episode runs on that scenario
            a = np.zeros(3, np.float32)
            for _ in range(3):
                assert_bitwise_equal(env.step(a), ref.step(a), f"reset {i} step")
    env.close()
    ref.close()
    assert len({e["seed"] for e in entries}) == n
