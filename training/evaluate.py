"""Evaluates saved SB3 models and the paper's baselines on the frozen suites.

    python training/evaluate.py [--models PATH ...] [--suites test ood paper]
        [--controllers asmc smc pid] [--baselines fixed tuned nn_tuner nn_tuner_tuned] [--out runs/eval]
        [--action-mode gains] [--plot-episodes 4]

Every policy runs through ``ddmr_env.evaluate`` on exactly the same env and suite
entries (scenario + reset seed), so the numbers are comparable row by row:

* a model ``.../model.zip`` (SB3). Beside it, an optional ``config.json`` gives the env
  kwargs it was trained with (``action_mode``, ``inner_controller``, ``episode_seconds``,
  ``control_period``, ...) and the algorithm (``ppo`` / ``sac`` / ``td3``); an optional
  ``vecnormalize.pkl`` is loaded (frozen: ``training=False``) and its ``normalize_obs``
  applied to each observation;
* the baselines ``fixed`` (K0 throughout), ``tuned`` (the shipped tuned constant gains),
  ``nn_tuner`` (the paper's NN gain tuner from K0) and ``nn_tuner_tuned`` (from the tuned
  gains), each under every ``--controllers`` velocity loop.

Per suite, into ``OUT/SUITE/``: ``table.md`` (one row per policy: mean ± 95 % CI
(worst) of each metric, divergences), ``episodes.csv`` (one row per episode per
policy), ``results.json`` (aggregates + episodes), and the figures ``trajectories.png``,
``errors.png``, ``torques.png``, ``gains.png``, ``velocities.png`` (the suite's first
``--plot-episodes`` episodes, one line per policy) and ``metrics.png`` (bar chart of the
aggregates). ``OUT/summary.md`` holds every suite's table.

``main(argv)`` returns ``{suite: {"table", "csv", "json", "figures": {...}}, "summary": path}``.
"""

import csv
import json
import math
import os
import sys
import time
import warnings
import zipfile
from dataclasses import dataclass, field
from typing import Any, Callable, Dict, List, Optional

import numpy as np

from ddmr_env._optional import missing

try:
    import tyro
except ImportError as e:
    raise missing("tyro", "demo", "training/evaluate.py") from e

# figures.py is a library module beside this script (plots only, no command line).
_HERE = os.path.dirname(os.path.abspath(__file__))
if _HERE not in sys.path:
    sys.path.insert(0, _HERE)
from figures import write_figures  # noqa: E402

from ddmr_env import _core  # noqa: E402
from ddmr_env._atomic import atomic_open, write_text  # noqa: E402
from ddmr_env.config import fields as config_fields  # noqa: E402
from ddmr_env.baselines import TUNED_SOURCES, load_tuned  # noqa: E402


@dataclass
class Args:
    models: List[str] = field(default_factory=list)
    """saved SB3 models (paths to ``model.zip``); a ``config.json`` and ``vecnormalize.pkl``
    beside each are used when present. An exported ``policy.json``
    (training/export_policy.py, training/ars.py, an ensemble) runs in NumPy; so does a
    ``model.zip`` with a ``policy.json`` beside it when stable-baselines3 is not
    installed. A folder means its ``model.zip``, or its ``policy.json`` when it has no
    ``model.zip``"""
    suites: List[str] = field(default_factory=lambda: ["test", "ood", "paper"])
    """suites to evaluate on: names (paper, test, validation, ood, torque) or suite JSON paths"""
    controllers: List[str] = field(default_factory=lambda: list(_core.INNER_CONTROLLERS))
    """velocity loops (inner_controller) under which the baselines run (default: every
    loop of the core, ``_core.INNER_CONTROLLERS``); a tuned baseline of a loop without
    shipped tuned gains is skipped with a note"""
    baselines: List[str] = field(default_factory=lambda: ["fixed", "tuned", "nn_tuner", "nn_tuner_tuned"])
    """baseline gain sources to evaluate (pass the flag with no value for none)"""
    out: str = "runs/eval"
    """output directory (one sub-directory per suite)"""
    action_mode: str = "gains"
    """action mode of models whose config.json does not give one (the baselines always
    close the paper's loop, so their action mode does not matter)"""
    algo: Optional[str] = None
    """algorithm (ppo, sac, td3) of models whose config.json does not name one;
    default: read from the model zip"""
    plot_episodes: int = 4
    """how many of each suite's first episodes the time-series figures show"""
    device: str = "cpu"
    """torch device to load the models on"""
    torch_threads: int = 1
    """torch CPU threads for model inference (one is fastest for single-observation MLPs)"""
    progress: bool = False
    """show a tqdm bar per (policy, suite)"""


def parse_args(argv: Optional[List[str]] = None) -> Args:
    """``Args`` from the command line (tyro: every field is a ``--flag``, its docstring the
    help; ``--progress`` / ``--no-progress``; a list flag with no value is empty)."""
    return tyro.cli(Args, args=argv, description=__doc__.split("\n\n")[0])


# --- policies ---------------------------------------------------------------------------
#: DDMRFaultEnv kwargs a model's ``env_kwargs`` (config.json, policy.json) may carry:
#: ``EnvConfig``'s fields and ``core_config`` (``gain_source`` and ``fixed_gains`` are the
#: evaluation's business, ``scenario`` the suite's).
ENV_KWARGS = tuple(f for f in config_fields() if f not in ("gain_source", "fixed_gains")) + ("core_config",)
#: Those read from a config.json's ``args`` and top level too: not the core-only fields,
#: whose names the training scripts' own flags share (``args.k0`` is ``"tuned"`` there).
ARGS_ENV_KWARGS = (
    "action_mode",
    "inner_controller",
    "episode_seconds",
    "control_period",
    "physics_dt",
    "reward_weights",
    "divergence_bound",
    "max_torque",
    "core_config",
    "obs_history",
    "observe_fault",
    "reward_mode",
)
ALGOS = ("ppo", "sac", "td3")


@dataclass
class PolicySpec:
    """One row of the tables: what ``ddmr_env.evaluate`` gets."""

    label: str
    policy: Any  # an SB3 model or a baseline name
    env_kwargs: Dict[str, Any]
    kind: str  # "model" or "baseline"
    controller: str
    gain_source: str
    obs_transform: Optional[Callable] = None
    source: Optional[str] = None  # model path
    backend: str = "the Rust core's classical loop"  # what computes the actions (the report says)


def _read_config(model_path: str) -> dict:
    """config.json beside the model, or one level up (a train.py checkpoint lives in
    RUN/checkpoints/model_N_steps.zip)."""
    d = os.path.dirname(os.path.abspath(model_path))
    for path in (os.path.join(d, "config.json"), os.path.join(os.path.dirname(d), "config.json")):
        if os.path.exists(path):
            with open(path) as f:
                return json.load(f)
    return {}


def _vecnormalize_path(model_path: str) -> Optional[str]:
    """vecnormalize.pkl beside the model, or SB3's CheckpointCallback name for
    model_N_steps.zip (model_vecnormalize_N_steps.pkl)."""
    d, stem = os.path.dirname(model_path), os.path.splitext(os.path.basename(model_path))[0]
    cands = [os.path.join(d, "vecnormalize.pkl")]
    if stem.endswith("_steps") and "_" in stem:
        prefix, steps = stem[: -len("_steps")].rsplit("_", 1)
        cands.insert(0, os.path.join(d, f"{prefix}_vecnormalize_{steps}_steps.pkl"))
    return next((c for c in cands if os.path.exists(c)), None)


def _config_env_kwargs(cfg: dict) -> dict:
    """Env kwargs from a config.json: a nested ``env_kwargs``/``env`` dict wins over an
    ``args`` dict, which wins over top-level keys."""
    out: dict = {}
    for src, names in (
        (cfg, ARGS_ENV_KWARGS),
        (cfg.get("args") or {}, ARGS_ENV_KWARGS),
        (cfg.get("env") or {}, ENV_KWARGS),
        (cfg.get("env_kwargs") or {}, ENV_KWARGS),
    ):
        if isinstance(src, dict):
            out.update({k: v for k, v in src.items() if k in names and v is not None})
    return out


def _config_algo(cfg: dict) -> Optional[str]:
    for src in (cfg.get("args") or {}, cfg):
        if isinstance(src, dict):
            for key in ("algo", "algorithm", "algo_name"):
                if isinstance(src.get(key), str):
                    return src[key].lower()
    return None


def _zip_algo(model_path: str) -> Optional[str]:
    """The algorithm named by the policy class SB3 saved in the zip's ``data``."""
    try:
        with zipfile.ZipFile(model_path) as z:
            data = z.read("data").decode()
    except (OSError, KeyError, zipfile.BadZipFile):
        return None
    for algo in ALGOS:
        if f"stable_baselines3.{algo}." in data or f"sb3_contrib.{algo}." in data:
            return algo
    return None


def _sb3_available() -> bool:
    try:
        import stable_baselines3  # noqa: F401
        import torch  # noqa: F401
    except ImportError:
        return False
    return True


def _label(path: str) -> str:
    d = os.path.dirname(os.path.abspath(path))
    run = (
        os.path.basename(os.path.dirname(d)) + "/" + os.path.basename(d)
        if os.path.basename(d) == "checkpoints"
        else os.path.basename(d)
    )
    stem = os.path.splitext(os.path.basename(path))[0]
    return run if stem in ("model", "policy") else f"{run}/{stem}"


def load_exported(path: str, args: Args) -> PolicySpec:
    """An exported policy.json, run by ``ddmr_env.policy`` in NumPy (its observation
    normalisation is inside the policy)."""
    from ddmr_env.policy import load_policy

    pol = load_policy(path)
    env_kwargs = {"action_mode": args.action_mode}
    env_kwargs.update({k: v for k, v in pol.env_kwargs.items() if k in ENV_KWARGS and v is not None})
    return PolicySpec(
        label=_label(path),
        policy=pol,
        env_kwargs=env_kwargs,
        kind="model",
        controller=env_kwargs.get("inner_controller", "asmc"),
        gain_source="agent",
        source=os.path.abspath(path),
        backend=f"NumPy (ddmr_env.policy from {os.path.relpath(path)})",
    )


def load_model(path: str, args: Args) -> PolicySpec:
    """A saved model with its config.json env kwargs and frozen VecNormalize; or an
    exported policy.json (in NumPy), also in place of a model.zip when SB3 is missing."""
    if os.path.isdir(path):
        # A folder: its model.zip, or its policy.json when it has only that (ARS runs,
        # ensembles).
        zipped, exported_only = os.path.join(path, "model.zip"), os.path.join(path, "policy.json")
        path = exported_only if not os.path.exists(zipped) and os.path.exists(exported_only) else zipped
    if path.endswith(".json"):
        return load_exported(path, args)
    exported = os.path.join(os.path.dirname(os.path.abspath(path)), "policy.json")
    if not _sb3_available():
        if os.path.exists(exported):
            print(
                f"stable-baselines3/torch not installed: running {exported} (the exported policy, NumPy) "
                f"in place of {path}"
            )
            return load_exported(exported, args)
        raise SystemExit(
            f'{path} needs stable-baselines3 (pip install "ddmr-env[sb3]"), and no exported '
            f"policy.json is beside it (training/export_policy.py writes one)"
        )
    import stable_baselines3 as sb3
    import torch
    from stable_baselines3.common.vec_env import VecNormalize

    from ddmr_env.sb3 import DDMRVecEnv

    if not os.path.exists(path):
        raise FileNotFoundError(f"no model at {path}")
    cfg = _read_config(path)
    env_kwargs = {"action_mode": args.action_mode}
    env_kwargs.update(_config_env_kwargs(cfg))
    algo = _config_algo(cfg) or args.algo or _zip_algo(path)
    if algo not in ALGOS:
        raise ValueError(f"{path}: cannot tell the algorithm (got {algo!r}); pass --algo among {list(ALGOS)}")
    if args.torch_threads > 0:
        torch.set_num_threads(args.torch_threads)
    model = getattr(sb3, algo.upper()).load(path, device=args.device)
    obs_transform = None
    vn_path = _vecnormalize_path(path)
    if vn_path is not None:
        with warnings.catch_warnings():  # SB3 complains that the native VecEnv has no render_mode
            warnings.filterwarnings("ignore", message=".*render_mode.*")
            vn = VecNormalize.load(vn_path, DDMRVecEnv(1, scenario="paper", **env_kwargs))
        vn.training = False
        vn.norm_reward = False
        obs_transform = vn.normalize_obs
    return PolicySpec(
        label=_label(path),
        policy=model,
        env_kwargs=env_kwargs,
        kind="model",
        controller=env_kwargs.get("inner_controller", "asmc"),
        gain_source="agent",
        obs_transform=obs_transform,
        source=os.path.abspath(path),
        backend=f"torch (stable-baselines3 {algo.upper()} from {os.path.relpath(path)})",
    )  # vn_path, if any, is where obs_transform's statistics came from


def build_policies(args: Args) -> List[PolicySpec]:
    specs = [load_model(m, args) for m in args.models]
    seen: Dict[str, int] = {}
    for s in specs:  # two runs with the same directory name
        seen[s.label] = seen.get(s.label, 0) + 1
        if seen[s.label] > 1:
            s.label = f"{s.label}#{seen[s.label]}"
    tuned = load_tuned()["controllers"]
    for c in args.controllers:
        for b in args.baselines:
            if b in TUNED_SOURCES and c not in tuned:
                print(
                    f"note: no tuned gains for {c!r} in ddmr_env/baselines/tuned_gains.json: "
                    f"baseline {b!r} / {c.upper()} skipped (python training/tune_baselines.py --controllers {c})",
                    file=sys.stderr,
                )
                continue
            specs.append(
                PolicySpec(
                    label=f"{b} / {c.upper()}",
                    policy=b,
                    env_kwargs={"inner_controller": c},
                    kind="baseline",
                    controller=c,
                    gain_source=b,
                )
            )
    return specs


def versions() -> str:
    """The versions of the packages that computed the numbers (torch and SB3 if installed)."""
    from importlib import metadata

    import ddmr_env

    out = [f"ddmr_env {ddmr_env.__version__}"]
    for dist in ("numpy", "gymnasium", "torch", "stable-baselines3"):
        try:
            out.append(f"{dist} {metadata.version(dist)}")
        except metadata.PackageNotFoundError:
            if dist == "torch":
                out.append("torch not installed")
    return ", ".join(out) + f", Python {sys.version.split()[0]}"


def backends(specs: List[PolicySpec]) -> List[str]:
    """One line per model (what ran it: NumPy's policy.json or torch) and one for the baselines."""
    lines = [f"{s.label}: {s.backend}" for s in specs if s.kind != "baseline"]
    base = [s for s in specs if s.kind == "baseline"]
    if base:
        names = sorted({s.gain_source for s in base}, key=[s.gain_source for s in base].index)
        ctrls = sorted({s.controller.upper() for s in base}, key=[s.controller.upper() for s in base].index)
        lines.append(f"baselines {', '.join(names)} × {', '.join(ctrls)}: {base[0].backend}")
    return lines


# --- evaluation -------------------------------------------------------------------------
def run_suite(specs: List[PolicySpec], suite: str, args: Args) -> Dict[str, dict]:
    """``{label: evaluate(...) result + "traces" of the first plot_episodes episodes}``."""
    import ddmr_env

    entries = ddmr_env.load_suite(suite)
    results = {}
    for s in specs:
        t0 = time.perf_counter()
        r = ddmr_env.evaluate(s.policy, entries, progress=args.progress, obs_transform=s.obs_transform, **s.env_kwargs)
        r["suite"] = suite
        r["seconds"] = time.perf_counter() - t0
        if args.plot_episodes > 0:
            rec = ddmr_env.evaluate(
                s.policy,
                entries[: args.plot_episodes],
                progress=False,
                obs_transform=s.obs_transform,
                record=True,
                **s.env_kwargs,
            )
            r["traces"] = rec["traces"]
            r["trace_episodes"] = rec["episodes"]
        results[s.label] = r
        print(f"  {suite:>8s} {s.label:<28s} {len(r['episodes']):4d} episodes in {r['seconds']:.2f} s")
    return results


# --- tables and files -------------------------------------------------------------------
#: (metric, column title, format) of the Markdown table.
TABLE_COLUMNS = (
    ("score", "score (lower is better)", ".2f"),
    ("rmse_position", "position RMSE [m]", ".3f"),
    ("post_fault_rmse", "post-fault RMSE [m]", ".3f"),
    ("recovery_time", "recovery time [s]", ".2f"),
    ("effort", "effort [N²m²s]", ".0f"),
    ("chattering", "chattering [N m/s]", ".0f"),
    ("saturation", "saturation", ".3f"),
    ("return", "return", ".2f"),
)


def _cell(a: dict, fmt: str, n_total: int) -> str:
    if a["n"] == 0:
        return "–"
    ci = "" if math.isnan(a["ci95"]) else f" ± {a['ci95']:{fmt}}"
    worst = f" ({a['worst']:{fmt}})" if a["n"] > 1 else ""
    nn = f" [n={a['n']}]" if a["n"] != n_total else ""
    return f"{a['mean']:{fmt}}{ci}{worst}{nn}"


def markdown_table(specs: List[PolicySpec], results: Dict[str, dict], suite: str) -> str:
    n = len(next(iter(results.values()))["episodes"]) if results else 0
    lines = [
        f"Suite `{suite}` ({n} episodes). Cells: mean ± half-width of its 95 % bootstrap CI (worst episode); "
        "[n=…] where the metric is defined on fewer episodes (post-fault metrics need a fault). "
        "Recovery time is censored at the end of the episode.",
        "",
        "| policy | controller | " + " | ".join(c[1] for c in TABLE_COLUMNS) + " | diverged |",
        "|---|---|" + "---:|" * (len(TABLE_COLUMNS) + 1),
    ]
    for s in specs:
        agg = results[s.label]["aggregate"]
        cells = [_cell(agg[k], fmt, n) for k, _, fmt in TABLE_COLUMNS]
        d = agg["diverged"]
        lines.append(f"| {s.label} | {s.controller.upper()} | " + " | ".join(cells) + f" | {d['count']}/{d['n']} |")
    return "\n".join(lines) + "\n"


CSV_META = ("policy", "kind", "controller", "gain_source", "suite", "name", "seed", "fault", "reference", "steps")


def write_csv(path: str, specs: List[PolicySpec], results: Dict[str, dict], suite: str) -> None:
    import ddmr_env.evaluation as ev

    metric_cols = list(ev.METRICS) + ["diverged", "duration"]
    with atomic_open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(list(CSV_META) + metric_cols)
        for s in specs:
            for e in results[s.label]["episodes"]:
                meta = dict(
                    policy=s.label,
                    kind=s.kind,
                    controller=s.controller,
                    gain_source=s.gain_source,
                    suite=suite,
                    name=e["name"],
                    seed=e["seed"],
                    fault=e["fault"] or "none",
                    reference=e["reference"],
                    steps=e["steps"],
                )
                w.writerow([meta[k] for k in CSV_META] + [e.get(k) for k in metric_cols])


def _jsonable(x):
    """NaN/inf → None (strict JSON), numpy → Python."""
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, (np.floating, float)):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def write_json(path: str, specs: List[PolicySpec], results: Dict[str, dict], suite: str) -> None:
    doc = {
        "suite": suite,
        "policies": {
            s.label: {
                "kind": s.kind,
                "controller": s.controller,
                "gain_source": s.gain_source,
                "source": s.source,
                "backend": s.backend,
                "env_kwargs": results[s.label]["env_kwargs"],
                "seconds": results[s.label]["seconds"],
                "aggregate": results[s.label]["aggregate"],
                "episodes": results[s.label]["episodes"],
            }
            for s in specs
        },
    }
    write_text(path, json.dumps(_jsonable(doc), indent=1))


# --- main -------------------------------------------------------------------------------
def main(argv: Optional[List[str]] = None) -> dict:
    args = parse_args(argv)
    import ddmr_env  # noqa: F401  (registers the env; fails early if _core is missing)
    from ddmr_env import _core

    for c in args.controllers:
        if c not in _core.INNER_CONTROLLERS:
            raise SystemExit(f"--controllers: unknown controller {c!r}; allowed: {' '.join(_core.INNER_CONTROLLERS)}")
    from ddmr_env.baselines import BASELINES

    for b in args.baselines:
        if b not in BASELINES:
            raise SystemExit(f"--baselines: unknown baseline {b!r}; allowed: {' '.join(BASELINES)}")
    t_start = time.perf_counter()
    specs = build_policies(args)
    if not specs:
        raise SystemExit("nothing to evaluate: give --models and/or --baselines with --controllers")
    os.makedirs(args.out, exist_ok=True)
    print(f"== Evaluating {len(specs)} policies on the suites {', '.join(args.suites)} ==")
    for line in backends(specs):
        print(f"  {line}")
    print(f"  ({versions()})\n")
    outputs: dict = {}
    summary = []
    all_results: Dict[str, Dict[str, dict]] = {}
    for suite in args.suites:
        name = os.path.splitext(os.path.basename(suite))[0]
        d = os.path.join(args.out, name)
        os.makedirs(d, exist_ok=True)
        print(f"== Suite '{name}': every policy on the same entries ==")
        results = run_suite(specs, suite, args)
        table = markdown_table(specs, results, name)
        paths = {
            "table": os.path.join(d, "table.md"),
            "csv": os.path.join(d, "episodes.csv"),
            "json": os.path.join(d, "results.json"),
        }
        write_text(paths["table"], table)
        write_csv(paths["csv"], specs, results, name)
        write_json(paths["json"], specs, results, name)
        t0 = time.perf_counter()
        paths["figures"] = write_figures(d, specs, results, suite, args.plot_episodes)
        print(f"  {name:>8s} figures in {time.perf_counter() - t0:.1f} s\n")
        print(f"-- Results on suite '{name}' (also in {paths['table']}) --")
        print(table)
        summary.append(f"## {name}\n\n{table}")
        outputs[name] = paths
        all_results[name] = results
    outputs["summary"] = os.path.join(args.out, "summary.md")
    write_text(outputs["summary"], "# Evaluation\n\n" + "\n".join(summary))
    outputs["report"] = os.path.join(args.out, "report.md")
    write_text(outputs["report"], report(specs, all_results, outputs, args, argv, time.perf_counter() - t_start))
    print(f"done in {time.perf_counter() - t_start:.1f} s; wrote:")
    for name, paths in outputs.items():
        if name in ("summary", "report"):
            continue
        print(f"  {name}: {paths['table']}, {paths['csv']}, {paths['json']}")
        print("         " + ", ".join(paths["figures"].values()))
    print(f"  summary: {outputs['summary']}")
    print(f"report: {outputs['report']}")
    return outputs


def compare(model: dict, ref: dict, ref_label: str) -> List[str]:
    """Lines comparing a model with a reference row on identical suite entries: the
    paired difference in score and position RMSE (bootstrap 95 % CI, wins/losses),
    chattering, effort and divergences."""
    from ddmr_env.evaluation import paired

    a, b = model["aggregate"], ref["aggregate"]
    lines = []
    for metric, unit in (("score", ""), ("rmse_position", " m")):
        d = paired(model, ref, metric)
        lines.append(
            f"- {metric}: {a[metric]['mean']:.4f}{unit} vs {b[metric]['mean']:.4f}{unit}; paired difference "
            f"{d['mean']:+.4f} [{d['lo']:+.4f}, {d['hi']:+.4f}] (95 % bootstrap CI), better on {d['wins']} "
            f"of {d['n']} entries, worse on {d['losses']}; Wilcoxon p = {d['p_value']:.2g}"
        )
    ratio = lambda k: a[k]["mean"] / b[k]["mean"] if b[k]["mean"] else float("nan")  # noqa: E731
    lines.append(
        f"- chattering {a['chattering']['mean']:.0f} vs {b['chattering']['mean']:.0f} N m/s "
        f"({ratio('chattering'):.2f}×); effort {a['effort']['mean']:.0f} vs {b['effort']['mean']:.0f} "
        f"N²m²s ({ratio('effort'):.2f}×); divergences {a['diverged']['count']} vs {b['diverged']['count']}"
    )
    return lines


#: Rows every model is compared with in the report, the strongest first.
#: Each model of the report is compared with these rows where they ran: the tuned SMC (the
#: best classical row of test and ood), the tuned ASMC (of torque), the NN tuner, K0.
REPORT_REFERENCES = ("tuned / SMC", "tuned / ASMC", "nn_tuner_tuned / ASMC", "fixed / ASMC")


def report(specs, all_results, outputs, args, argv, seconds) -> str:
    """report.md: every suite's table, each model compared with the tuned SMC and ASMC (and
    the NN tuner from tuned gains, and K0) on identical entries, and the figures."""
    lines = [
        "# ddmr-env evaluation report",
        "",
        f"Command: `python training/evaluate.py {' '.join(argv if argv is not None else sys.argv[1:])}` "
        f"({seconds:.0f} s).",
        "",
        f"Versions: {versions()}.",
        "",
        "What computed each policy's actions (an exported policy.json runs in NumPy; its actions can "
        "differ from torch's in the last digits):",
        "",
        *[f"- {line}" for line in backends(specs)],
        "",
        "Every policy ran on exactly the same suite entries (scenario and reset seed). "
        "The baselines close the paper's loop with the paper's K0 (`fixed`), the tuned constant gains "
        "(`tuned`, ddmr_env/baselines/tuned_gains.json), or the paper's NN tuner started from K0 "
        "(`nn_tuner`) or from the tuned gains (`nn_tuner_tuned`). Score: a cost, lower is better "
        '(docs/model.md "Metrics").',
        "",
    ]
    models = [s for s in specs if s.kind != "baseline"]
    for name, results in all_results.items():
        lines += [f"## Suite `{name}`", "", open(outputs[name]["table"]).read().rstrip(), ""]
        for m in models:
            for ref in REPORT_REFERENCES:
                if ref in results and m.label in results:
                    lines += [f"**{m.label} vs {ref} on `{name}`:**", ""]
                    lines += compare(results[m.label], results[ref], ref) + [""]
        for key, path in outputs[name]["figures"].items():
            lines.append(f"![{name} {key}]({os.path.relpath(path, args.out)})")
        lines.append("")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main(sys.argv[1:])
