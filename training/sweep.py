"""A grid of trainings and their evaluations as Ray Tune trials.

    python training/sweep.py                                  # the default grid on this machine
    python training/sweep.py --smoke                          # 2 tiny trials (< 3 min on 2 cores)
    python training/sweep.py --algos ppo sac --action-modes gains torques --seeds 0 1 2 --budgets 300000 \\
        --train-args="--num-envs 4 --obs-history 4" --name my_grid
    python training/sweep.py --address auto                   # on an existing Ray cluster
    python training/sweep.py --name my_sweep                  # run again after an interruption: resumes
    python training/sweep.py --baselines                      # also run the baseline search (tune_baselines.py)

Each trial is one point of (algorithm × action mode × seed × budget): it runs
``training/train.py`` into ``STORAGE/NAME/runs/<run>/`` (exactly the run folder that
train.py writes: config.json, checkpoints/, best/, eval/scores.json, model.zip) and then
``training/evaluate.py`` on the best validation model (the lowest validation score), writing
``<run>/suites/<suite>/results.json`` for every ``--eval-suites`` suite. The trial
reports the mean score, position RMSE, chattering and divergences of each suite, and the
best validation score and its step, to Tune.

Interruptions: Tune keeps the experiment state in ``STORAGE/NAME``; running the same
command again restores it (``Tuner.restore``): finished trials are kept, unfinished
and errored ones run again, and a training that was cut short continues from its last
checkpoint (``train.py --resume``), so no finished step is lost.

``training/leaderboard.py --sweep STORAGE/NAME`` turns the results into the
leaderboard.
"""

from __future__ import annotations

import glob
import json
import shlex
import os
import subprocess
import sys
import time
from dataclasses import dataclass, field
from typing import List, Optional

from ddmr_env._optional import missing

HERE = os.path.dirname(os.path.abspath(__file__))
TRAIN = os.path.join(HERE, "train.py")
# checkpoints.py is a library module beside this script (which checkpoints are whole).
if HERE not in sys.path:
    sys.path.insert(0, HERE)
EVALUATE = os.path.join(HERE, "evaluate.py")


@dataclass
class Args:
    algos: List[str] = field(default_factory=lambda: ["ppo"])
    """algorithms (ppo, sac, td3)"""
    action_modes: List[str] = field(default_factory=lambda: ["gains"])
    """action modes (gains, torques)"""
    seeds: List[int] = field(default_factory=lambda: [0, 1, 2, 3, 4])
    """training seeds"""
    budgets: List[int] = field(default_factory=lambda: [1_000_000])
    """total environment steps per training"""
    train_args: str = "--num-envs 16 --batch-size 512 --target-kl 0.02 --eval-freq 25000"
    """further train.py flags for every trial, as one string, given as --train-args="..." (default:
    v0.2's PPO recipe on K0; the Makefile's `make sweep` has the leaderboard's grids)"""
    eval_suites: List[str] = field(default_factory=lambda: ["test", "ood"])
    """suites each trained policy is evaluated on"""
    name: str = "default"
    """experiment name: STORAGE/NAME holds Tune's state and the run folders"""
    storage: str = "runs/sweeps"
    """where experiments go"""
    address: Optional[str] = None
    """Ray cluster address ("auto", "ray://host:10001"); None starts Ray on this machine"""
    concurrency: Optional[int] = None
    """trials at once (None: one per CPU of the cluster)"""
    cpus_per_trial: float = 1.0
    """CPUs Tune reserves per trial"""
    baselines: bool = False
    """also run the baseline search (training/tune_baselines.py) on the same Ray cluster first"""
    smoke: bool = False
    """2 trials (PPO gains, seeds 0 and 1) at 1024 steps, evaluated on `paper`: an end-to-end check"""
    export_best: Optional[str] = None
    """after the sweep, copy the run whose best model has the lowest mean validation score
    (the score train.py chose best/ by, from each run's eval/scores.json; runs without one
    are evaluated on the validation suite) into this folder: model, VecNormalize statistics,
    config and provenance.txt (how training/models/ppo_gains is chosen)"""


def run_name(config: dict) -> str:
    return f"DDMRFault-v0__{config['algo']}__{config['action_mode']}__s{config['seed']}__b{config['budget']}"


def best_model(run_dir: str) -> str:
    best = os.path.join(run_dir, "best", "best_model.zip")
    return best if os.path.exists(best) else os.path.join(run_dir, "model.zip")


def _die_with_parent() -> None:
    """In the child: be killed when the trial's worker dies (Linux), so that a killed
    sweep leaves no training running on its own into the run folder."""
    if sys.platform.startswith("linux"):
        import ctypes
        import signal

        PR_SET_PDEATHSIG = 1
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)


def run_state(run_dir: str, log) -> tuple:
    """(finished, resumable) for a trial's run folder: finished when its final model
    opens, resumable when it has a complete checkpoint (``checkpoints.py``; the
    incomplete ones after it are written to ``log``)."""
    if HERE not in sys.path:  # a Ray worker runs this function without the module's top
        sys.path.insert(0, HERE)
    from checkpoints import latest_complete, zip_problem

    model = os.path.join(run_dir, "model.zip")
    if os.path.exists(model) and zip_problem(model) is None:
        return True, False
    cfg = os.path.join(run_dir, "config.json")
    if not os.path.exists(cfg):
        return False, False
    with open(cfg) as f:
        a = json.load(f)["args"]
    ck, skipped = latest_complete(run_dir, normalize=a.get("normalize", True), replay_buffer=a.get("algo") != "ppo")
    for why in skipped:
        print(f"{run_dir}: skipping checkpoint {why}", file=log, flush=True)
    return False, ck is not None


def trial(config: dict) -> None:
    """One Ray Tune trial: train (or resume) one run, evaluate it, report."""
    from ray import tune

    runs_dir = config["runs_dir"]
    name = run_name(config)
    run_dir = os.path.join(runs_dir, name)
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    log = open(os.path.join(runs_dir, f"{name}.log"), "a")
    # One writer per run folder: a trial of a killed sweep can outlive its driver for a
    # few seconds (its worker notices late); the restored trial waits for it here. The
    # children inherit the lock, so it is held until the last of them has exited.
    import fcntl

    lock = open(os.path.join(runs_dir, f"{name}.lock"), "w")
    fcntl.flock(lock, fcntl.LOCK_EX)
    done, resumable = run_state(run_dir, log)
    if done:
        argv = None  # trained to the end already (interrupted during its evaluation)
    elif resumable:
        argv = ["--resume", run_dir, "--progress-bar", "false"]
    else:
        if os.path.isdir(run_dir):  # started but never checkpointed whole: start over
            import shutil

            shutil.rmtree(run_dir)
        argv = [
            "--algo",
            config["algo"],
            "--action-mode",
            config["action_mode"],
            "--seed",
            str(config["seed"]),
            "--total-timesteps",
            str(config["budget"]),
            "--runs-dir",
            runs_dir,
            "--run-name",
            name,
            "--progress-bar",
            "false",
            *config["train_args"],
        ]
    if argv is not None:
        subprocess.run(
            [sys.executable, TRAIN, *argv],
            check=True,
            stdout=log,
            stderr=subprocess.STDOUT,
            env=env,
            preexec_fn=_die_with_parent,
        )
    out = os.path.join(run_dir, "suites")
    subprocess.run(
        evaluate_command(run_dir, config["eval_suites"], out),
        check=True,
        stdout=log,
        stderr=subprocess.STDOUT,
        env=env,
        preexec_fn=_die_with_parent,
    )
    report = {"run_dir": run_dir}
    if os.path.exists(scores_path(run_dir)):
        with open(scores_path(run_dir)) as f:
            best = json.load(f)["best"]
        if best is not None:
            report["validation/best_score"], report["validation/best_step"] = best["mean_score"], best["step"]
    for suite in config["eval_suites"]:
        with open(os.path.join(out, suite, "results.json")) as f:
            res = next(iter(json.load(f)["policies"].values()))
        agg = res["aggregate"]
        for k in ("score", "rmse_position", "chattering"):
            report[f"{suite}/{k}"] = agg[k]["mean"]
        report[f"{suite}/diverged"] = agg["diverged"]["count"]
    tune.report(report)


def train_flags(saved: dict) -> str:
    """The train.py flags that reproduce a run's saved config (those not at their default,
    or not at their ``--recipe`` value)."""
    import dataclasses
    import importlib.util

    spec = importlib.util.spec_from_file_location("ddmr_train_script", TRAIN)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    skip = {"run_name", "runs_dir", "resume", "progress_bar", "export"}
    # A recipe fills the flags not given: what it sets is the default to differ from.
    recipe = mod.RECIPES.get(saved.get("recipe"), {})
    out = []
    for f in dataclasses.fields(mod.Args):
        default = f.default_factory() if f.default_factory is not dataclasses.MISSING else f.default
        default = recipe.get(f.name, default)
        v = saved.get(f.name, default)
        if f.name in skip or v == default:
            continue
        flag = "--" + f.name.replace("_", "-")
        out.append(
            f"{flag} {' '.join(map(str, v))}"
            if isinstance(v, list)
            else f"{flag} {str(v).lower() if isinstance(v, bool) else v}"
        )
    return " ".join(out)


def scores_path(run_dir: str) -> str:
    """The run's validation record, written by train.py (``ddmr_env.sb3_training.ScoreHistory``)."""
    return os.path.join(run_dir, "eval", "scores.json")


def evaluate_command(run: str, suites: List[str], out: str) -> List[str]:
    """training/evaluate.py of the run's best model on ``suites`` alone (no baselines,
    no episode plots) into ``out``."""
    return [
        sys.executable, EVALUATE, "--models", best_model(run), "--suites", *suites,
        "--controllers", "--baselines", "--plot-episodes", "0", "--out", out,
    ]  # fmt: skip


def validation_score(run: str) -> tuple:
    """(mean validation score of the run's best model, the entries it is over, where it
    came from). From the run's own record when it has one: the score by which train.py
    chose best/, computed by ``ddmr_env.evaluate`` as training/evaluate.py computes it.
    Runs without one (trained before the record existed, or with --eval-freq 0) have
    their best model evaluated on the whole `validation` suite by training/evaluate.py."""
    path = scores_path(run)
    if os.path.exists(path):
        with open(path) as f:
            d = json.load(f)
        if d["best"] is not None:
            return d["best"]["mean_score"], tuple(d["entries"]), f"eval/scores.json, step {d['best']['step']}"
    out = os.path.join(run, "suites")
    res_path = os.path.join(out, "validation", "results.json")
    if not os.path.exists(res_path):
        subprocess.run(
            evaluate_command(run, ["validation"], out),
            check=True,
            stdout=subprocess.DEVNULL,
        )
    with open(res_path) as f:
        pol = next(iter(json.load(f)["policies"].values()))
    return pol["aggregate"]["score"]["mean"], tuple(e["name"] for e in pol["episodes"]), "training/evaluate.py"


def export_best(exp: str, dest: str, command: str) -> str:
    """Copies the run of ``exp`` whose best model has the lowest mean validation score
    (``validation_score``; every run's score must be over the same entries)."""
    from ddmr_env._atomic import copy_file, write_text

    scored = []
    for cfg in sorted(glob.glob(os.path.join(exp, "runs", "*", "config.json"))):
        run = os.path.dirname(cfg)
        score, entries, source = validation_score(run)
        scored.append((score, run, entries, source))
    if not scored:
        raise SystemExit(f"no finished run under {exp}/runs")
    if len({entries for _, _, entries, _ in scored}) > 1:
        raise SystemExit(
            "the runs' validation scores are over different entries (--eval-entries differs, or some runs have "
            "no eval/scores.json): "
            + ", ".join(f"{os.path.basename(r)}: {len(e)} entries ({src})" for _, r, e, src in scored)
        )
    scored.sort(key=lambda x: (x[0], x[1]))
    score, run, entries, source = scored[0]
    os.makedirs(dest, exist_ok=True)
    model = best_model(run)
    vn = os.path.join(os.path.dirname(model), "vecnormalize.pkl")
    if os.path.exists(vn):
        copy_file(vn, os.path.join(dest, "vecnormalize.pkl"))
    copy_file(os.path.join(run, "config.json"), os.path.join(dest, "config.json"))
    copy_file(model, os.path.join(dest, "model.zip"))
    with open(os.path.join(run, "config.json")) as f:
        a = json.load(f)["args"]
    lines = [
        f"command: {command}",
        f"chosen: {os.path.basename(run)} ({os.path.relpath(model, run)}), the lowest mean validation score "
        f"of the sweep's runs ({len(entries)} entries)",
        "validation score by run: " + ", ".join(f"{os.path.basename(r)}: {v:.4f} ({src})" for v, r, _, src in scored),
        "reproduce this run alone: python training/train.py " + train_flags(a),
    ]
    if os.path.exists(scores_path(run)):
        with open(scores_path(run)) as f:
            evals = json.load(f)["evaluations"]
        lines.append(
            "validation mean score by step: " + ", ".join(f"{e['step']}: {e['mean_score']:.4f}" for e in evals)
        )
    write_text(os.path.join(dest, "provenance.txt"), "\n".join(lines) + "\n")
    print(f"exported {model} (validation score {score:.4f}) to {dest}")
    return run


def main(argv=None) -> str:
    try:
        import tyro
    except ImportError as e:
        raise missing("tyro", "sweep", "training/sweep.py") from e

    args = tyro.cli(Args, args=argv)
    if args.smoke:
        args.algos, args.action_modes, args.seeds, args.budgets = ["ppo"], ["gains"], [0, 1], [1024]
        args.train_args = "--num-envs 4 --n-steps 128 --batch-size 128 --n-epochs 2 --eval-freq 0 --checkpoint-freq 512"
        args.eval_suites = ["paper"]
        if args.name == "default":
            args.name = "smoke"
    try:
        import ray
        import stable_baselines3  # noqa: F401  (each trial trains an SB3 agent: training/train.py)
        from ray import tune
    except ImportError as e:
        raise missing("Ray Tune and stable-baselines3", "sweep", "training/sweep.py") from e

    # "local": a new Ray on this machine, never a stale cluster left in /tmp/ray.
    ray.init(
        address=args.address or "local",
        ignore_reinit_error=True,
        include_dashboard=False,
        log_to_driver=False,
        configure_logging=False,
    )
    if args.baselines:
        import runpy

        tb = runpy.run_path(os.path.join(HERE, "tune_baselines.py"))
        # On the Ray this sweep started (tune_baselines leaves it running); the shipped
        # file is written where the package is, whatever the working directory.
        tb["main"](["--out", os.path.join(os.path.dirname(HERE), "ddmr_env", "baselines", "tuned_gains.json")])
    storage = os.path.abspath(args.storage)
    exp = os.path.join(storage, args.name)
    runs_dir = os.path.join(exp, "runs")
    os.makedirs(runs_dir, exist_ok=True)
    trainable = tune.with_resources(trial, {"cpu": args.cpus_per_trial})
    if tune.Tuner.can_restore(exp):
        print(f"resuming the sweep in {exp}", flush=True)
        tuner = tune.Tuner.restore(exp, trainable=trainable, resume_errored=True)
    else:
        space = {
            "algo": tune.grid_search(list(args.algos)),
            "action_mode": tune.grid_search(list(args.action_modes)),
            "seed": tune.grid_search(list(args.seeds)),
            "budget": tune.grid_search(list(args.budgets)),
            "train_args": shlex.split(args.train_args),
            "eval_suites": list(args.eval_suites),
            "runs_dir": runs_dir,
        }
        from ddmr_env._atomic import write_json

        write_json(
            os.path.join(exp, "sweep.json"),
            {
                "command": "python training/sweep.py " + " ".join(sys.argv[1:] if argv is None else argv),
                "args": vars(args),
                "started": time.strftime("%Y-%m-%d %H:%M:%S"),
            },
            indent=1,
        )
        tuner = tune.Tuner(
            trainable,
            param_space=space,
            tune_config=tune.TuneConfig(max_concurrent_trials=args.concurrency or 0),
            run_config=tune.RunConfig(name=args.name, storage_path=storage, verbose=1),
        )
    grid = tuner.fit()
    df = grid.get_dataframe()
    cols = [c for c in df.columns if "/" in c and c.split("/")[0] in args.eval_suites] + ["run_dir"]
    errors = [r for r in grid if r.error is not None]
    print(df[[c for c in cols if c in df.columns]].to_string(), flush=True)
    print(f"{len(df)} trials in {exp}; {len(errors)} errored", flush=True)
    ray.shutdown()
    if errors:
        raise SystemExit(f"{len(errors)} trial(s) failed; rerun the same command to retry them")
    if args.export_best:
        export_best(
            exp, args.export_best, "python training/sweep.py " + " ".join(sys.argv[1:] if argv is None else argv)
        )
    return exp


if __name__ == "__main__":
    main()
