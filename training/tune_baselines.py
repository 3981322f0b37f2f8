"""Tune the classical baselines: the best constant kinematic gains K per inner controller.

    python training/tune_baselines.py                      # ASMC, SMC, PID; writes ddmr_env/baselines/tuned_gains.json
    python training/tune_baselines.py --smoke              # 2 trials per controller, into runs/ only
    python training/tune_baselines.py --address auto       # on an existing Ray cluster

For each inner controller the search runs Optuna's TPE sampler as Ray Tune trials over
the log box K = K0 ⊙ 10^a, a ∈ [−1, 1]³ (the gains action's box, [K0/10, 10 K0]),
minimising the mean episode score (docs/env.md "Score") on the ``validation`` suite
(disjoint from ``test`` and ``ood``). The paper's K0 is the first trial, so the tuned
gains are never worse than K0 on validation. Each trial is one ``ddmr_env.evaluate``
of ``gain_source="fixed"`` with ``fixed_gains=K``: exactly what the env runs.

Then the NN tuner started from the tuned gains is scored on the same suite, and the
file records gains, scores and provenance (command, budget, seed, versions).
``--concurrency 1`` (the default) makes the search sequential and so reproducible
from the recorded command; more concurrent trials finish sooner but let TPE see the
trials in an order that depends on timing.
"""

from __future__ import annotations

import json
import os
import sys
import time
from dataclasses import dataclass, field
from typing import List, Optional

import numpy as np

from ddmr_env import _core
from ddmr_env._optional import missing


@dataclass
class Args:
    controllers: List[str] = field(default_factory=lambda: list(_core.INNER_CONTROLLERS))
    """inner controllers to tune (default: every loop of the core, ``_core.INNER_CONTROLLERS``)"""
    trials: int = 150
    """trials per controller (the first is K0)"""
    seed: int = 0
    """seed of the TPE sampler"""
    suite: str = "validation"
    """the suite the score is measured on (never test or ood)"""
    concurrency: int = 1
    """trials at once (1: reproducible; more: faster, order-dependent)"""
    address: Optional[str] = None
    """Ray cluster address ("auto", "ray://host:10001"); None starts Ray on this machine"""
    storage: str = "runs/tune_baselines"
    """Ray Tune's experiment folders (one per controller; an interrupted search resumes from them)"""
    out: Optional[str] = "ddmr_env/baselines/tuned_gains.json"
    """the tuned-gains file to write (None: print only)"""
    smoke: bool = False
    """2 trials per controller, nothing shipped (out is ignored): a quick end-to-end check"""


K0 = (2.0, 150.0, 5.0)
NAMES = ("a_x", "a_y", "a_theta")


def gains_of(config: dict) -> tuple:
    return tuple(K0[i] * 10.0 ** float(config[n]) for i, n in enumerate(NAMES))


def summary(result: dict) -> dict:
    a = result["aggregate"]
    out = {k: a[k]["mean"] for k in ("score", "rmse_position", "chattering", "effort", "saturation")}
    out["diverged"] = a["diverged"]["count"]
    out["episodes"] = a["diverged"]["n"]
    return out


def trial(config: dict) -> None:
    """One Ray Tune trial: the mean validation score of constant gains."""
    from ray import tune

    import ddmr_env

    res = ddmr_env.evaluate(
        "fixed",
        suite=config["suite"],
        progress=False,
        inner_controller=config["controller"],
        fixed_gains=gains_of(config),
    )
    s = summary(res)
    tune.report(dict(s, gains=list(gains_of(config))))


def search(args: Args, controller: str) -> dict:
    import optuna
    from ray import tune
    from ray.tune.search.optuna import OptunaSearch

    name = f"{controller}__{args.suite}__seed{args.seed}__n{args.trials}"
    storage = os.path.abspath(args.storage)
    path = os.path.join(storage, name)
    tuner = None
    if tune.Tuner.can_restore(path):
        try:
            tuner = tune.Tuner.restore(path, trainable=trial, resume_errored=True)
            print(f"resuming the search in {path}")
        except Exception as e:  # an experiment state cut short (a full disk, a kill)
            aside = f"{path}.unreadable-{int(time.time())}"
            os.replace(path, aside)
            print(
                f"skipping the search state in {path}: it does not restore ({type(e).__name__}: {e}); "
                f"moved it to {aside} and starting the search again"
            )
    if tuner is None:
        space = {n: tune.uniform(-1.0, 1.0) for n in NAMES}
        space.update(controller=controller, suite=args.suite)
        algo = OptunaSearch(
            sampler=optuna.samplers.TPESampler(seed=args.seed),
            metric="score",
            mode="min",
            points_to_evaluate=[{n: 0.0 for n in NAMES}],
        )
        tuner = tune.Tuner(
            trial,
            param_space=space,
            # One actor evaluates trial after trial (no new worker process per trial).
            tune_config=tune.TuneConfig(
                search_alg=algo, num_samples=args.trials, max_concurrent_trials=args.concurrency, reuse_actors=True
            ),
            run_config=tune.RunConfig(name=name, storage_path=storage, verbose=0),
        )
    grid = tuner.fit()
    df = grid.get_dataframe()
    ok = df[np.isfinite(df["score"])]
    best = ok.loc[ok["score"].idxmin()]
    cfg = {n: float(best[f"config/{n}"]) for n in NAMES}
    return {"config": cfg, "trials": int(len(df)), "experiment": path, "best_trial_score": float(best["score"])}


def main(argv=None) -> dict:
    import tyro

    args = tyro.cli(Args, args=argv)
    if args.smoke:
        args.trials, args.out = 2, None
        args.storage = os.path.join(args.storage, f"smoke_{int(time.time())}")
    for c in args.controllers:
        if c not in _core.INNER_CONTROLLERS:
            raise SystemExit(
                f"--controllers: unknown controller {c!r}; choose among {', '.join(_core.INNER_CONTROLLERS)}"
            )
    try:
        import optuna
        import ray
    except ImportError as e:
        raise missing("Optuna and Ray Tune", "sweep", "training/tune_baselines.py") from e

    import ddmr_env

    # "local": a new Ray on this machine, never a stale cluster left in /tmp/ray. A caller
    # that already started Ray (training/sweep.py --baselines) keeps it.
    own_ray = not ray.is_initialized()
    ray.init(
        address=args.address or "local",
        ignore_reinit_error=True,
        include_dashboard=False,
        log_to_driver=False,
        configure_logging=False,
    )
    t0 = time.time()
    controllers = {}
    for c in args.controllers:
        found = search(args, c)
        gains = gains_of(found["config"])
        tuned = ddmr_env.evaluate("fixed", suite=args.suite, progress=False, inner_controller=c, fixed_gains=gains)
        nn = ddmr_env.evaluate("nn_tuner", suite=args.suite, progress=False, inner_controller=c, fixed_gains=gains)
        k0 = ddmr_env.evaluate("fixed", suite=args.suite, progress=False, inner_controller=c)
        controllers[c] = {
            "gains": list(gains),
            "log10_gains_over_k0": [found["config"][n] for n in NAMES],
            "validation_score": summary(tuned)["score"],
            "validation": summary(tuned),
            "nn_tuner_from_tuned_validation": summary(nn),
            "k0_validation": summary(k0),
            "trials": found["trials"],
        }
        print(
            f"{c}: K = ({gains[0]:.4g}, {gains[1]:.4g}, {gains[2]:.4g}); validation score "
            f"{controllers[c]['validation_score']:.4f} (K0 {summary(k0)['score']:.4f}, "
            f"NN tuner from tuned {summary(nn)['score']:.4f}) after {found['trials']} trials",
            flush=True,
        )
    if own_ray:
        ray.shutdown()
    cmd = "python training/tune_baselines.py " + " ".join(sys.argv[1:] if argv is None else argv)
    doc = {
        "version": 1,
        "score_version": _core.SCORE["version"],
        "provenance": {
            "command": cmd.strip(),
            "suite": args.suite,
            "trials_per_controller": args.trials,
            "sampler": "optuna TPESampler",
            "seed": args.seed,
            "concurrency": args.concurrency,
            "search_box": "K = K0 * 10**a, a in [-1, 1]^3, K0 = (2, 150, 5); K0 is the first trial",
            "objective": "mean episode score on the suite (lower is better)",
            "wall_seconds": round(time.time() - t0, 1),
            "ddmr_env": ddmr_env.__version__,
            "ray": ray.__version__,
            "optuna": optuna.__version__,
            "date": time.strftime("%Y-%m-%d"),
        },
        "controllers": controllers,
    }
    if args.out:
        from ddmr_env._atomic import write_text

        os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
        write_text(args.out, json.dumps(doc, indent=1, allow_nan=False, default=lambda o: None) + "\n")
        print(f"wrote {args.out}")
    return doc


if __name__ == "__main__":
    main()
