"""Augmented Random Search on the episode score: a linear residual gain schedule around
the tuned gains, trained on paired episodes (docs/results.md "Random search on the score").

    python training/ars.py --out runs/ars/runs/s0 --seed 0                 # about 10 min here
    python training/ars.py --out runs/ars/runs/s0 --seed 0 --eval-suites test ood torque

ARS V2-t of Mania, Guy and Recht (2018), "Simple random search of static linear policies
is competitive for reinforcement learning": the policy is

    a = b · tanh(W x + c),   x = clip((obs − μ) / σ, −5, 5),

with W, c zero at the start, so the untrained policy is a = 0: exactly the tuned
constant gains (K0 = the tuned gains of ``--inner-controller``; tested). With
``--hidden H`` the policy has one tanh layer of H units before that one,
a = b · tanh(W₂ tanh(W₁ x + c₁) + c₂): W₁, c₁ drawn once from the run's seed
(N(0, 1/F) entries, F the features) and trained with the rest, W₂, c₂ zero at the start,
so the untrained policy is still the tuned gains. Each iteration
draws ``--directions`` Gaussian directions δ_k of (W, c) and rolls θ ± ν δ_k on the same
``--episodes`` fresh scenario draws (common random numbers: the ± pair and every
direction see identical scenarios, noise and disturbances), so that the paired difference
of their mean score is what the step follows; the ``--top`` directions with the best
max(r₊, r₋) make the step θ += α / (b σ_R) Σ (r₊ − r₋) δ_k, σ_R the standard deviation of
their 2b returns. The reward is ``reward_mode="score"``, whose return is −score + S0 with
S0 the same for every candidate on a draw: the fitness is the ranked score itself.

``--init`` starts instead from an exported ARS policy (another run's best checkpoint), its
normalisation included; ``--nominal`` trains the policy as the rescue of a gated policy
around a frozen nominal one, the gate memoryless or latching (``--gate-feature``).

μ and σ are fitted once, on episodes of the untrained policy, then frozen (so the saved
policy is exactly the one trained; σ has a floor of 0.05 per entry, which keeps the
agent's own gain observations, constant before training, from being amplified). Every
``--eval-every`` iterations the policy is evaluated on the frozen ``validation`` suite;
``best/policy.json`` is the lowest mean validation score so far (an exported policy:
``ddmr_env.policy``, ``training/evaluate.py --models best/policy.json``, ``make demo``).
Each iteration's directions and scenario seeds are functions of (``--seed``, iteration),
so an interrupted run continues bit for bit from ``state.json`` (rerun the same
command). The run folder has ``config.json`` in ``training/train.py``'s layout, so
``training/leaderboard.py --sweeps`` ranks it.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import time
from dataclasses import asdict, dataclass, field
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np
from gymnasium.utils import seeding

from ddmr_env._optional import missing

try:
    import tyro
except ImportError as e:
    raise missing("tyro", "demo", "training/ars.py") from e

from ddmr_env import DDMRFaultVectorEnv, _core, evaluate
from ddmr_env._atomic import copy_file, write_text
from ddmr_env.env import core_seed
from ddmr_env.baselines import tuned_gains
from ddmr_env.policy import (
    ENSEMBLE_FORMAT,
    FORMAT,
    GATED_FORMAT,
    AnyPolicy,
    GATE_FEATURES,
    MEMORY_COUNT_SCALE,
    GatedPolicy,
    MlpPolicy,
    gate_weight,
    gated_policy_dict,
    load_policy,
    memory_advance,
    policy_from_dict,
    position_error,
)
from ddmr_env.suites import load_suite

HERE = os.path.dirname(os.path.abspath(__file__))
#: Scenario seeds of training draws start here: far from every frozen suite's seeds
#: (1e6 ... 4e6 + 99, training/make_suites.py), one block of 1e7 per run seed.
SEED_BASE = 100_000_000
OBS_CLIP = 5.0
#: Flags a resumed run may change (--iterations extends or shortens the run).
RESUMABLE = ("out", "eval_suites", "num_threads", "iterations", "keep_checkpoints")
#: Flags that are not part of a run's recipe: the resumable ones and the export commands.
NOT_RECIPE = RESUMABLE + ("export_best", "export_ensemble", "runs")
STD_FLOOR = 0.05
#: The description of a gated checkpoint of ``--nominal``.
RESCUE_DESCRIPTION = "the rescue trained by training/ars.py --nominal under the gate, the nominal policy frozen"
FEATURES = ("history-mean", "history-trend", "history-mean+reference", "history-mean+memory", "all")
#: What ``history-mean+reference`` adds to the window means: the measured and reference
#: velocities, then every ``preview_*`` entry (the reference's preview, docs/env.md
#: "Observations").
VELOCITIES = ("v", "w", "v_r", "w_r")


def reference_entries(names: List[str]) -> List[int]:
    """The observation entries ``history-mean+reference`` adds, in order."""
    return [names.index(n) for n in VELOCITIES] + [i for i, n in enumerate(names) if n.startswith("preview_")]


#: The diagnostic frame's quantities (docs/env.md "Diagnostic frames").
FRAME = 9
#: The samplers ``--scenario`` names or mixes.
SAMPLERS = tuple(_core.SAMPLERS)


def projection(names: List[str], features: str) -> np.ndarray:
    """P (F, D): the features are P x of the normalised observation x (linear, so the
    exported policy folds P into its first layer). ``history-mean+memory`` reads the
    memory rescue's input (``ddmr_env.policy.memory_advance``: the observation, the mean
    observation since the gate opened, the open steps; 2 D + 1 entries): P is then
    (2 F + 1, 2 D + 1), the window means of the observation, those of the mean, the count."""
    d = len(names)
    if features == "history-mean+memory":
        p0 = projection(names, "history-mean")
        f = p0.shape[0]
        p = np.zeros((2 * f + 1, 2 * d + 1))
        p[:f, :d] = p0
        p[f : 2 * f, d : 2 * d] = p0
        p[2 * f, 2 * d] = 1.0
        return p
    if features == "all":
        return np.eye(d)
    frames = [i for i, n in enumerate(names) if n.endswith("_t-0")]
    # The privileged fault channel (observe_fault) follows the frames: its entries are
    # features of their own.
    fault = [i for i, n in enumerate(names) if n.startswith("fault_")]
    start, h = frames[0], (d - len(fault) - frames[0]) // FRAME
    trend = features == "history-trend"
    extra = reference_entries(names) if features == "history-mean+reference" else []
    rows = FRAME * (2 if trend else 1) + len(extra)
    p = np.zeros((rows + len(fault), d))
    for j, i in enumerate(extra):  # after the window means (which stay rows 0..8)
        p[FRAME + j, i] = 1.0
    for q in range(FRAME):
        p[q, [start + k * FRAME + q for k in range(h)]] = 1.0 / h
        if trend:
            # Newest half of the frames (k = 0 is the newest) minus the oldest half: how
            # each quantity moved over the window (a fault's onset, a growing error).
            half = h // 2
            p[FRAME + q, [start + k * FRAME + q for k in range(half)]] = 1.0 / half
            p[FRAME + q, [start + k * FRAME + q for k in range(h - half, h)]] = -1.0 / half
    for j, i in enumerate(fault):
        p[rows + j, i] = 1.0
    return p


@dataclass
class Args:
    out: str = "runs/ars/runs/s0"
    """run folder: config.json, state.json (resume), scores.json, best/ and final/ policy.json"""
    seed: int = 0
    """the run's seed: its directions and its training scenario draws"""
    iterations: int = 100
    """ARS iterations (each rolls 2 · directions · episodes whole episodes)"""
    directions: int = 16
    """random directions per iteration (N)"""
    top: int = 8
    """directions kept for the step (b ≤ N)"""
    episodes: int = 16
    """scenario draws per iteration, shared by every candidate of the iteration"""
    noise: float = 0.05
    """ν: the perturbation's scale in parameter space"""
    step_size: float = 0.02
    """α: the step's scale"""
    scenario: str = "random"
    """training scenario sampler (``random``: the distribution of test and validation;
    ``broad``: every fault kind), or a mixture of samplers joined by ``+``
    (``random+broad``): draw j of an iteration (and of the normaliser's episodes) comes
    from sampler j mod S, so every iteration sees the same share of each"""
    inner_controller: str = "smc"
    """the velocity loop under the gains (smc: the best classical row of test and ood)"""
    obs_history: int = 10
    """diagnostic frames in the observation (10 = 0.5 s at the 0.05 s control period)"""
    observe_fault: bool = False
    """**privileged**: the env's fault channel (k_R, k_L, active) as three more features: a
    teacher, listed apart from the fair rows by the leaderboard"""
    features: str = "history-mean"
    """what the linear map reads: ``history-mean`` (each of the 9 diagnostic quantities
    averaged over the H frames, normalised: 9 features, 30 parameters), ``history-trend``
    (those 9 means and, per quantity, the mean of the newest ⌊H/2⌋ frames minus that of
    the oldest ⌊H/2⌋: 18 features), ``history-mean+reference`` (the 9 means, then v, w,
    v_r, w_r and the reference's six preview coordinates: 19 features; a ``history-mean``
    policy is one of these with zero weights on the ten, so ``--init`` takes it),
    ``history-mean+memory`` (a latching rescue only, ``--gate-feature position_error_peak``:
    the 9 means, the 9 means of the mean observation since the gate opened and the number
    of those steps ÷ 100, ``ddmr_env.policy.memory_advance``: 19 features; a
    ``history-mean`` rescue is one with zero weights on the ten) or ``all``
    (every normalised observation entry: 111 × 3 parameters)"""
    hidden: int = 0
    """0: the linear policy; H > 0: one tanh layer of H units before it (W₁ drawn from the
    run's seed, trained with the rest; the output layer starts at zero)"""
    residual_bound: float = 1.0
    """b: |a| ≤ b decades around the tuned gains (1: the env's whole box)"""
    normalizer_episodes: int = 64
    """episodes of the untrained policy that fit the observation normalisation"""
    eval_every: int = 10
    """iterations between validation evaluations (and checkpoints)"""
    eval_suite: str = "validation"
    """the suite checkpoints are selected on (``validation_ood`` for a run trained on ``--scenario ood``),
    or suites joined by ``+`` (``validation+validation_ood``): then the checkpoint's score is
    the mean over the suites of its mean score ÷ the tuned gains' (the untrained policy's)
    mean score on that suite, so that each suite weighs the same whatever its score scale
    (1.0: the tuned gains)"""
    draw_normalise: bool = False
    """standardise each training draw's returns across the iteration's candidates (mean 0,
    std 1) before averaging over draws: every draw weighs the same in the step, whatever its
    sampler's score scale (for mixtures such as ``random+broad+ood``, where ``ood``'s scores
    are ten times ``random``'s)"""
    validation_entries: int = 0
    """evaluate on the suite's first n entries only (0: all; smaller for smoke runs)"""
    episode_seconds: float = 20.0
    """episode horizon [s] (the suites' 20 s; shorter for smoke runs)"""
    eval_suites: List[str] = field(default_factory=list)
    """after training, evaluate best/policy.json on these suites into OUT/suites/ (training/evaluate.py)"""
    num_threads: int = 1
    """threads of the training vector env (1: serial; 0: all cores)"""
    keep_checkpoints: bool = False
    """also write every checkpoint's policy to OUT/checkpoints/NNNN/policy.json (NNNN the
    iteration), to score them later on other suites; not part of the recipe"""
    export_best: Optional[str] = None
    """instead of training: copy the run of ``--runs`` whose best checkpoint has the lowest
    mean validation score into this folder (policy.json, config.json, scores.json and a
    provenance.txt), as ``sweep.py --export-best`` does for SB3 runs"""
    export_ensemble: Optional[str] = None
    """instead of training: write into this folder an ensemble of every finished run of
    ``--runs`` (their best/policy.json; format ``ddmr-ensemble-policy/1``, the mean of the
    members' actions), its validation scores (scores.json) and a provenance.txt"""
    runs: str = "runs/ars/runs"
    """the run folders ``--export-best`` chooses from (``--export-ensemble``: all of them)"""
    nominal: Optional[str] = None
    """an exported policy (its policy.json or folder), trained for the same env: the trained
    policy is then the **rescue** of a gated policy (format ``ddmr-gated-policy/1``) that
    acts with ``(1 − g) a_nominal + g a_rescue``, g = clip((‖(x_e, y_e)‖ − threshold) /
    width + 1/2, 0, 1), the nominal policy frozen; rollouts, the normaliser's episodes,
    checkpoints and exports are of the gated policy"""
    gate_threshold: float = 0.6
    """with ``--nominal``: the gate's position error threshold [m] (g = 1/2 there)"""
    gate_width: float = 0.3
    """with ``--nominal``: the gate's ramp width [m] (g goes from 0 to 1 across it)"""
    gate_feature: str = "position_error"
    """with ``--nominal``: the error the gate reads (``ddmr_env.policy.GATE_FEATURES``):
    ``position_error`` (now) or ``position_error_peak`` (its largest value in the episode
    so far, a latch: each rollout env keeps its own peak from its reset)"""
    fault_weights: str = ""
    """training draws weighted by fault kind, ``kind=w`` pairs joined by commas
    (``torque_loe=2``: twice as many torque-LOE draws as the sampler gives, relative to the
    other kinds; kinds ``none`` and ``ddmr_env._core.FAULT_KINDS``, unnamed kinds weigh 1):
    each iteration's ``--episodes`` draws are accepted, in order, from that iteration's own
    block of candidate seeds with probability w / max w by their scenario's fault kind
    (``weighted_seeds``), so the draws follow the sampler reweighted; empty: the
    sampler's own draws (the normaliser's episodes are never reweighted)"""
    init: Optional[str] = None
    """start from this exported ARS policy (a run's ``best`` folder or its policy.json, of
    the same env, ``--hidden`` and ``--features``) instead of the tuned gains: its
    parameters (the first layer's W recovered from its W P by P's pseudo-inverse) and its
    normalisation (no normaliser episodes); with ``--nominal`` it is the rescue's start"""


def parse_args(argv: Optional[Sequence[str]] = None) -> Args:
    """``Args`` from the command line (tyro: every field is a ``--flag``, its docstring the help)."""
    args = tyro.cli(Args, args=argv, description=__doc__.split("\n\n")[0])
    for name in ("iterations", "directions", "top", "episodes", "eval_every", "normalizer_episodes"):
        if getattr(args, name) < 1:
            raise SystemExit(f"--{name.replace('_', '-')} must be at least 1, got {getattr(args, name)}")
    if args.top > args.directions:
        raise SystemExit(f"--top ({args.top}) must not exceed --directions ({args.directions})")
    if args.hidden < 0:
        raise SystemExit(f"--hidden must be 0 (linear) or a number of units, got {args.hidden}")
    if not (0.0 < args.residual_bound <= 1.0):
        raise SystemExit(f"--residual-bound must be in (0, 1], got {args.residual_bound}")
    if args.features not in FEATURES:
        raise SystemExit(f"--features {args.features!r}: allowed {' '.join(FEATURES)}")
    if args.features in ("history-mean", "history-mean+reference", "history-mean+memory") and args.obs_history < 1:
        raise SystemExit(f"--features {args.features} needs --obs-history >= 1")
    if args.features == "history-trend" and args.obs_history < 2:
        raise SystemExit("--features history-trend needs --obs-history >= 2")
    for name in args.eval_suite.split("+"):
        try:
            load_suite(name)
        except (ValueError, OSError) as e:
            raise SystemExit(f"--eval-suite {args.eval_suite!r}: {e}") from None
    samplers = args.scenario.split("+")
    unknown = [x for x in samplers if x not in SAMPLERS]
    if unknown:
        raise SystemExit(
            f"--scenario {args.scenario!r}: {unknown[0]!r} is not a sampler (allowed: {' '.join(SAMPLERS)})"
        )
    if args.episodes % len(samplers) or args.normalizer_episodes % len(samplers):
        raise SystemExit(
            f"--scenario {args.scenario!r} mixes {len(samplers)} samplers: --episodes ({args.episodes}) and "
            f"--normalizer-episodes ({args.normalizer_episodes}) must be multiples of {len(samplers)}"
        )
    fault_weights(args.fault_weights)  # refuses a malformed --fault-weights at parse time
    if not (args.noise > 0 and args.step_size > 0):
        raise SystemExit("--noise and --step-size must be positive")
    if not (math.isfinite(args.gate_threshold) and args.gate_threshold >= 0):
        raise SystemExit(f"--gate-threshold must be finite and >= 0 [m], got {args.gate_threshold}")
    if not (math.isfinite(args.gate_width) and args.gate_width > 0):
        raise SystemExit(f"--gate-width must be finite and > 0 [m], got {args.gate_width}")
    if args.gate_feature not in GATE_FEATURES:
        raise SystemExit(f"--gate-feature {args.gate_feature!r}: allowed {' '.join(GATE_FEATURES)}")
    if args.features == "history-mean+memory" and (args.nominal is None or args.gate_feature != "position_error_peak"):
        raise SystemExit(
            "--features history-mean+memory is a latching rescue's: give --nominal and "
            "--gate-feature position_error_peak (the memory starts when the gate opens)"
        )
    if args.nominal is not None and not (args.export_best or args.export_ensemble):
        nominal_policy(args)  # refuses a missing file or another env's policy at parse time
    if args.init is not None and not (args.export_best or args.export_ensemble):
        init_data(args)  # refuses a missing file or a policy of another env or shape
    return args


def fault_weights(spec: str) -> Dict[str, float]:
    """``--fault-weights``' pairs as {kind: w} ({} when empty); a malformed pair, an unknown
    kind or a weight that is not finite and positive is refused naming it."""
    kinds = ("none", *_core.FAULT_KINDS)
    out: Dict[str, float] = {}
    for pair in filter(None, (p.strip() for p in spec.split(","))):
        kind, eq, w = pair.partition("=")
        try:
            weight = float(w) if eq else math.nan
        except ValueError:
            weight = math.nan
        if kind not in kinds:
            raise SystemExit(f"--fault-weights {spec!r}: {kind!r} is not a fault kind (allowed: {' '.join(kinds)})")
        if not (math.isfinite(weight) and weight > 0):
            raise SystemExit(f"--fault-weights {spec!r}: {pair!r} needs a finite weight > 0, as in torque_loe=2")
        out[kind] = weight
    return out


#: Candidate seeds per iteration of a ``--fault-weights`` run: its own block, apart from
#: the unweighted draws (it · episodes + j) and the normaliser's (9e6 + j) up to 500 iterations.
WEIGHTED_BLOCK = 10_000


def weighted_seeds(samplers: List[str], weights: Dict[str, float], run_seed: int, it: int, n_ep: int) -> List[int]:
    """Iteration ``it``'s ``n_ep`` training seeds under ``--fault-weights``: draw j comes
    from sampler j mod S as without weights; candidate seeds of the iteration's block are
    tried in order and accepted with probability w(kind) / max w (uniforms from the run's
    seed and the iteration), the kind read from the very scenario ``reset(seed)`` draws
    (``_core.sample_scenario`` of ``core_seed``)."""
    top = max(weights.values())
    rng = np.random.default_rng([run_seed, it, 3])
    base = SEED_BASE + run_seed * 10_000_000 + 4_000_000 + it * WEIGHTED_BLOCK
    out: List[int] = []
    cand = base
    for j in range(n_ep):
        sampler = samplers[j % len(samplers)]
        while True:
            if cand >= base + WEIGHTED_BLOCK:
                raise SystemExit(f"--fault-weights: fewer than {n_ep} draws accepted in {WEIGHTED_BLOCK} candidates")
            s, cand = cand, cand + 1
            fault = _core.sample_scenario(sampler, core_seed(seeding.np_random(s)[0])).get("fault")
            kind = fault["kind"] if fault else "none"
            if rng.random() < weights.get(kind, 1.0) / top:
                out.append(s)
                break
    return out


def nominal_policy(args: Args) -> Optional[AnyPolicy]:
    """``--nominal``'s policy (None without it), checked to be trained for this run's env."""
    if args.nominal is None:
        return None
    try:
        pol = load_policy(args.nominal)
    except (OSError, ValueError) as e:
        raise SystemExit(f"--nominal {args.nominal}: {e}") from None
    if isinstance(pol, GatedPolicy):
        raise SystemExit(f"--nominal {args.nominal}: a gated policy cannot be the nominal part of another")
    want = env_kwargs(args)
    if pol.env_kwargs != want:
        diff = sorted(k for k in set(want) | set(pol.env_kwargs) if want.get(k) != pol.env_kwargs.get(k))
        raise SystemExit(
            f"--nominal {args.nominal}: trained for another env ({', '.join(diff)} differ from this run's); "
            "give the flags it was trained with (--inner-controller, --obs-history, --observe-fault, ...)"
        )
    return pol


def init_data(args: Args) -> Dict[str, Any]:
    """``--init``'s exported policy dict, checked to be a plain ARS policy of this run's env,
    ``--hidden`` and ``--residual-bound``."""
    assert args.init is not None
    path = os.path.join(args.init, "policy.json") if os.path.isdir(args.init) else args.init
    try:
        with open(path) as f:
            data = json.load(f)
        pol = policy_from_dict(data)
    except (OSError, ValueError) as e:
        raise SystemExit(f"--init {args.init}: {e}") from None
    if isinstance(pol, GatedPolicy) and isinstance(pol.rescue, MlpPolicy):
        # A gated checkpoint of ars.py --nominal: its rescue is the start (this run's own
        # --nominal and gate flags give the rest).
        data, pol = dict(data["rescue"]), pol.rescue
    if not isinstance(pol, MlpPolicy) or not str(data.get("description", "")).startswith("ARS"):
        raise SystemExit(f"--init {args.init}: not a plain ARS policy (an ensemble has no one theta)")
    if pol.env_kwargs != env_kwargs(args):
        raise SystemExit(f"--init {args.init}: trained for another env than this run's flags give")
    layers = data["layers"]
    if len(layers) != (3 if args.hidden else 2) or (args.hidden and len(layers[0]["bias"]) != args.hidden):
        raise SystemExit(f"--init {args.init}: its layers do not match --hidden {args.hidden}")
    bound = layers[-1]["weight"][0][0]
    if bound != args.residual_bound:
        raise SystemExit(f"--init {args.init}: its residual bound is {bound}, this run's {args.residual_bound}")
    return dict(data)


def init_theta(data: Dict[str, Any], proj: np.ndarray) -> np.ndarray:
    """The flat parameters (as ``Policies.unpack`` reads them) of an exported ARS policy
    whose first layer is W P: W = (W P) P⁺, checked to give W P back (a policy of D inputs
    starting a memory rescue, 2 D + 1 inputs: zero weights on the memory's D + 1)."""
    rows = []
    for k, layer in enumerate(data["layers"][:-1]):
        w = np.array(layer["weight"], dtype=np.float64)
        if k == 0:
            if proj.shape[1] == 2 * w.shape[1] + 1:
                w = np.concatenate([w, np.zeros((w.shape[0], w.shape[1] + 1))], axis=1)
            w_p = w
            w = w_p @ np.linalg.pinv(proj)
            if not np.allclose(w @ proj, w_p, rtol=1e-9, atol=1e-12):
                raise SystemExit("--init: its first layer is not a function of this run's --features")
        rows.append(np.concatenate([w, np.array(layer["bias"], dtype=np.float64)[:, None]], axis=1).ravel())
    return np.concatenate(rows)


def env_kwargs(args: Args) -> Dict[str, Any]:
    """The env the policy runs in: gains mode around the tuned gains, the score as reward."""
    return dict(
        action_mode="gains",
        inner_controller=args.inner_controller,
        obs_history=args.obs_history,
        reward_mode="score",
        episode_seconds=args.episode_seconds,
        core_config={"k0": list(tuned_gains(args.inner_controller))},
        **({"observe_fault": True} if args.observe_fault else {}),
    )


class Policies:
    """K policies over the frozen normalisation, one per env, each a flat parameter vector:
    the linear a = b · tanh(W x + c) (``hidden`` = 0; W, c row-major as (A, F + 1)) or
    a = b · tanh(W₂ tanh(W₁ x + c₁) + c₂) (W₁, c₁ as (H, F + 1), then W₂, c₂ as (A, H + 1))."""

    def __init__(
        self,
        mean: np.ndarray,
        std: np.ndarray,
        bound: float,
        proj: np.ndarray,
        n_act: int,
        hidden: int = 0,
        gate: Optional[Tuple[AnyPolicy, float, float, str]] = None,
        memory: bool = False,
    ) -> None:
        self.mean, self.std, self.bound, self.proj = mean, std, bound, proj
        self.n_act, self.hidden = n_act, hidden
        #: (nominal policy, threshold, width, feature): the policies are then a gated
        #: policy's rescue.
        self.gate = gate
        #: The gate keeps each env's peak position error (``rollout`` passes it).
        self.stateful = gate is not None and gate[3] == "position_error_peak"
        #: The rescue reads ``memory_advance``'s (obs, mean obs since the gate opened,
        #: count): the state is then (peak, count, mean) per env, and the inputs are
        #: normalised by (μ, μ, 0) and (σ, σ, MEMORY_COUNT_SCALE).
        self.memory = memory
        if memory and not self.stateful:
            raise ValueError("a memory rescue needs a latching gate (position_error_peak)")
        if memory:
            self.in_mean = np.concatenate([mean, mean, [0.0]])
            self.in_std = np.concatenate([std, std, [MEMORY_COUNT_SCALE]])
        else:
            self.in_mean, self.in_std = mean, std
        f1 = proj.shape[0] + 1
        self.shapes = [(n_act, f1)] if hidden == 0 else [(hidden, f1), (n_act, hidden + 1)]
        self.size = sum(r * c for r, c in self.shapes)

    def initial(self, seed: int) -> np.ndarray:
        """The untrained parameters: zero (linear), or W₁, c₁ ~ N(0, 1/F) from ``seed`` and
        W₂ = c₂ = 0 (so a = 0 either way)."""
        theta = np.zeros(self.size)
        if self.hidden:
            h, f1 = self.shapes[0]
            rng = np.random.default_rng([seed, 2**31])  # apart from the iterations' streams
            theta[: h * f1] = rng.standard_normal(h * f1) / math.sqrt(f1 - 1)
        return theta

    def unpack(self, theta: np.ndarray) -> List[np.ndarray]:
        """theta (n, P) → its layers, (n, rows, cols) each."""
        out, k = [], 0
        for r, c in self.shapes:
            out.append(theta[:, k : k + r * c].reshape(-1, r, c))
            k += r * c
        return out

    def features(self, obs: np.ndarray) -> np.ndarray:
        """(n, F + 1): P times the normalised, clipped input (the observation, or a memory
        rescue's (obs, mean, count)), and a 1 for the bias."""
        x = np.clip((obs.astype(np.float64) - self.in_mean) / self.in_std, -OBS_CLIP, OBS_CLIP)
        return np.concatenate([x @ self.proj.T, np.ones((x.shape[0], 1))], axis=1)

    def initial_state(self, n: int, dim: int) -> Optional[np.ndarray]:
        """The gate's state of n envs at their reset (None: a memoryless gate or none):
        each env's peak error 0, and with a memory a count 0 (its mean then unread)."""
        if not self.stateful:
            return None
        return np.zeros((n, 2 + dim)) if self.memory else np.zeros(n)

    def next_state(self, obs: np.ndarray, state: Optional[np.ndarray]) -> Optional[np.ndarray]:
        """The gate's state after ``obs`` (as ``GatedPolicy.predict`` returns it)."""
        if not self.stateful or state is None:
            return state
        if self.memory:
            return memory_advance(obs, state, self.gate[1], self.gate[2])[2]  # type: ignore[index]
        return np.maximum(state, position_error(obs))

    def actions(self, theta: np.ndarray, obs: np.ndarray, state: Optional[np.ndarray] = None) -> np.ndarray:
        """theta (n, P), obs (n, D) → actions (n, A); with a gate, the gated policy's
        (1 − g) a_nominal + g a, a the policies' own actions (a latching gate reads
        ``state``, each env's largest position error before ``obs``, with a memory the
        whole ``initial_state`` / ``next_state``)."""
        return self.step(theta, obs, state)[0]

    def step(
        self, theta: np.ndarray, obs: np.ndarray, state: Optional[np.ndarray] = None
    ) -> Tuple[np.ndarray, Optional[np.ndarray]]:
        """``actions`` and ``next_state`` in one pass (a memory advanced once), as a
        rollout needs them."""
        if self.memory:
            assert self.gate is not None
            g, x, nxt = memory_advance(obs, state, self.gate[1], self.gate[2])
        else:
            x, nxt = obs, self.next_state(obs, state)
            g = None if self.gate is None else gate_weight(obs, self.gate[1], self.gate[2], state)
        z = self.features(x)
        layers = self.unpack(theta)
        for w in layers[:-1]:
            h = np.tanh(np.einsum("naj,nj->na", w, z))
            z = np.concatenate([h, np.ones((h.shape[0], 1))], axis=1)
        a = self.bound * np.tanh(np.einsum("naj,nj->na", layers[-1], z))
        if self.gate is None or g is None:
            return a, nxt
        nominal = self.gate[0]
        return np.asarray((1.0 - g[:, None]) * nominal.action(obs) + g[:, None] * a), nxt

    def export(self, theta: np.ndarray, kwargs: Dict[str, Any], source: Dict[str, Any]) -> Dict[str, Any]:
        """One policy (theta (P,)) as an exported policy (``ddmr_env.policy``'s format): the
        frozen normalisation, the tanh layers (the first as W P, c) and a linear layer b · I;
        with a gate, the gated policy with that policy as its rescue."""
        plain = self._export_plain(theta, kwargs, source)
        if self.gate is None:
            return plain
        nominal, threshold, width, feature = self.gate
        return gated_policy_dict(
            dict(nominal.data), plain, threshold, width, source, RESCUE_DESCRIPTION, feature, self.memory
        )

    def _export_plain(self, theta: np.ndarray, kwargs: Dict[str, Any], source: Dict[str, Any]) -> Dict[str, Any]:
        a = self.n_act
        layers = [w[0] for w in self.unpack(theta[None, :])]
        dense = [
            {
                "weight": (w[:, :-1] @ self.proj if k == 0 else w[:, :-1]).tolist(),
                "bias": w[:, -1].tolist(),
                "activation": "tanh",
            }
            for k, w in enumerate(layers)
        ]
        description = "ARS linear policy: clip(b * tanh(W clip((obs - mean) / sqrt(var), -clip, clip) + c), -b, b)"
        if self.hidden:
            description = (
                f"ARS policy, one tanh layer of {self.hidden} units: "
                "clip(b * tanh(W2 tanh(W1 clip((obs - mean) / sqrt(var), -clip, clip) + c1) + c2), -b, b)"
            )
        return {
            "format": FORMAT,
            "description": description,
            "source": source,
            "env_kwargs": kwargs,
            "observation": {
                "dim": int(self.in_mean.size),
                "mean": self.in_mean.tolist(),
                "var": (self.in_std**2).tolist(),
                "epsilon": 0.0,
                "clip": OBS_CLIP,
            },
            "layers": dense
            + [{"weight": (self.bound * np.eye(a)).tolist(), "bias": [0.0] * a, "activation": "identity"}],
            "action": {"dim": a, "low": [-self.bound] * a, "high": [self.bound] * a},
        }


def rollout(
    venv: DDMRFaultVectorEnv, pol: Optional[Policies], theta: np.ndarray, seeds: List[int], collect: bool = False
) -> tuple:
    """Whole episodes of env k under theta[k] from scenario seed seeds[k] (``pol`` None:
    a = 0): the returns (n,), the env steps run, and the observations seen (with
    ``collect`` or ``pol`` None, for the normaliser)."""
    obs, _ = venv.reset(seed=seeds)
    n = len(seeds)
    ret = np.zeros(n)
    alive = np.ones(n, bool)
    steps = 0
    seen = [obs.copy()]
    # A latching gate's state: each env's largest position error so far (and a memory's).
    state = None if pol is None else pol.initial_state(n, obs.shape[1])
    while alive.any():
        if pol is None:
            act = np.zeros((n, venv.single_action_space.shape[0]))
        else:
            act, state = pol.step(theta, obs, state)
        obs, reward, term, trunc, _ = venv.step(act)
        ret += np.where(alive, reward, 0.0)
        steps += int(alive.sum())
        alive &= ~(term | trunc)
        if pol is None or collect:
            seen.append(obs[alive].copy())
    return ret, steps, np.concatenate(seen)


class MixedRollout:
    """Whole episodes over a mixture of samplers: env k runs draw j = k mod ``episodes``
    of its candidate, and draw j comes from sampler j mod S (one vector env per sampler).
    With one sampler it is exactly ``rollout`` on one vector env."""

    def __init__(
        self, samplers: List[str], n_envs: int, episodes: int, num_threads: int, kwargs: Dict[str, Any]
    ) -> None:
        draw = np.arange(n_envs) % episodes
        self.index = [np.flatnonzero(draw % len(samplers) == s) for s in range(len(samplers))]
        self.venvs = [
            DDMRFaultVectorEnv(num_envs=len(idx), scenario=name, num_threads=num_threads, full_info=False, **kwargs)
            for name, idx in zip(samplers, self.index)
        ]

    def __call__(self, pol: Optional[Policies], theta: np.ndarray, seeds: List[int], collect: bool = False) -> tuple:
        ret = np.zeros(len(seeds))
        steps, seen = 0, []
        for venv, idx in zip(self.venvs, self.index):
            r, n, obs = rollout(venv, pol, theta[idx], [seeds[k] for k in idx], collect)
            ret[idx] = r
            steps += n
            seen.append(obs)
        return ret, steps, np.concatenate(seen)

    def close(self) -> None:
        for venv in self.venvs:
            venv.close()


def validation_score(policy: AnyPolicy, args: Args, kwargs: Dict[str, Any]) -> Dict[str, Any]:
    """The checkpoint's score on ``--eval-suite``: its mean score, or with suites joined by
    ``+`` the mean over them of its mean score ÷ the tuned gains' (``by_suite`` holds each
    suite's mean, the tuned gains' mean and divergences; ``scores`` every entry's score in
    suite order)."""
    names = args.eval_suite.split("+")
    scores: List[float] = []
    diverged, by_suite = 0, {}
    for name in names:
        entries = load_suite(name)
        if args.validation_entries:
            entries = entries[: args.validation_entries]
        res = evaluate(policy, suite=entries, progress=False, **kwargs)
        sc = [float(e["score"]) for e in res["episodes"]]
        div = int(sum(bool(e["diverged"]) for e in res["episodes"]))
        scores += sc
        diverged += div
        if len(names) > 1:
            tuned = _tuned_mean(name, args.validation_entries, kwargs)
            by_suite[name] = {"mean_score": float(np.mean(sc)), "tuned_mean_score": tuned, "diverged": div}
    if len(names) == 1:
        return {"mean_score": float(np.mean(scores)), "diverged": diverged, "scores": scores}
    rel = float(np.mean([v["mean_score"] / v["tuned_mean_score"] for v in by_suite.values()]))
    return {"mean_score": rel, "diverged": diverged, "scores": scores, "by_suite": by_suite}


_TUNED: Dict[Tuple[str, int, str], float] = {}


def _tuned_mean(suite: str, limit: int, kwargs: Dict[str, Any]) -> float:
    """The tuned gains' mean score on ``suite`` (its first ``limit`` entries; 0: all) in the
    env of ``kwargs``: the untrained policy's, a = 0 (cached per process)."""
    key = (suite, limit, json.dumps(kwargs, sort_keys=True))
    if key not in _TUNED:
        entries = load_suite(suite)
        if limit:
            entries = entries[:limit]
        zero = np.zeros(3)
        res = evaluate(lambda obs: zero, suite=entries, progress=False, **kwargs)
        _TUNED[key] = float(np.mean([e["score"] for e in res["episodes"]]))
    return _TUNED[key]


def candidate_returns(per_draw: np.ndarray, normalise: bool) -> np.ndarray:
    """Each candidate's return (candidates, draws) -> (candidates,): the mean over draws,
    or with ``normalise`` (``--draw-normalise``) the mean of each draw's returns standardised
    across the candidates, which a draw's scale and offset do not change."""
    if normalise:
        sd = per_draw.std(axis=0)
        per_draw = (per_draw - per_draw.mean(axis=0)) / np.where(sd > 0, sd, 1.0)
    return np.asarray(per_draw.mean(axis=1))


def _write_policy(path: str, data: Dict[str, Any]) -> None:
    os.makedirs(os.path.dirname(path), exist_ok=True)
    write_text(path, json.dumps(data) + "\n")


def export_best(runs: str, out: str) -> str:
    """Copies the run with the lowest best validation score into ``out``; returns its folder."""
    found = []
    for d in sorted(os.listdir(runs)) if os.path.isdir(runs) else []:
        p = os.path.join(runs, d, "scores.json")
        if os.path.exists(os.path.join(runs, d, "config.json")) and os.path.exists(p):
            with open(p) as f:
                ev = json.load(f)["evaluations"]
            found.append((min(e["mean_score"] for e in ev), d, ev))
    if not found:
        raise SystemExit(f"--export-best: no finished run (config.json and scores.json) under {runs}")
    score, name, ev = min(found)
    src = os.path.join(runs, name)
    os.makedirs(out, exist_ok=True)
    for rel, dst in (
        ("best/policy.json", "policy.json"),
        ("config.json", "config.json"),
        ("scores.json", "scores.json"),
    ):
        copy_file(os.path.join(src, rel), os.path.join(out, dst))
    with open(os.path.join(src, "config.json")) as f:
        a = json.load(f)["args"]["ars"]

    def flag(k: str, v: Any) -> str:
        name = k.replace("_", "-")
        if isinstance(v, bool):  # tyro's --x / --no-x
            return f"--{name}" if v else f"--no-{name}"
        return f"--{name} {v}"

    flags = " ".join(flag(k, v) for k, v in a.items() if k not in NOT_RECIPE)
    best = min(ev, key=lambda e: e["mean_score"])
    lines = [
        f"command: python training/ars.py --export-best {out} --runs {runs}",
        f"chosen: {name} (best/policy.json), the lowest mean validation score of the runs",
        "validation score by run: " + ", ".join(f"{d}: {s:.4f}" for s, d, _ in sorted(found)),
        f"reproduce this run alone: python training/ars.py --out {os.path.join(runs, name)} --iterations {a['iterations']} {flags}",
        f"best checkpoint: iteration {best['iteration']} ({best['env_steps']} env steps), validation score "
        f"{best['mean_score']:.4f}; untrained (the tuned gains) {ev[0]['mean_score']:.4f}",
        "validation score by iteration: " + ", ".join(f"{e['iteration']}: {e['mean_score']:.4f}" for e in ev),
    ]
    write_text(os.path.join(out, "provenance.txt"), "\n".join(lines) + "\n")
    print(f"exported {src} (validation score {score:.4f}) to {out}")
    return src


def export_ensemble(runs: str, out: str) -> Dict[str, Any]:
    """Writes ``out/policy.json``: the mean-action ensemble of every finished run's best
    checkpoint under ``runs`` (runs of one recipe: the same flags but the seed, checked),
    scored on the runs' validation suite; returns the policy dict."""
    found: List[str] = []
    members, member_best, recipes = [], {}, {}
    for d in sorted(os.listdir(runs)) if os.path.isdir(runs) else []:
        run = os.path.join(runs, d)
        if not all(os.path.exists(os.path.join(run, f)) for f in ("config.json", "scores.json", "best/policy.json")):
            continue
        found.append(d)
        with open(os.path.join(run, "best", "policy.json")) as f:
            members.append(json.load(f))
        with open(os.path.join(run, "scores.json")) as f:
            member_best[d] = min(e["mean_score"] for e in json.load(f)["evaluations"])
        with open(os.path.join(run, "config.json")) as f:
            ars = json.load(f)["args"].get("ars")
        if not isinstance(ars, dict):
            raise SystemExit(f"--export-ensemble: {run} is not an ARS run (config.json has no args.ars)")
        # A seed's --init (its own starting run, say) may differ like its seed.
        recipes[d] = {k: v for k, v in ars.items() if k not in NOT_RECIPE + ("seed", "init")}
    if not found:
        raise SystemExit(f"--export-ensemble: no finished run (config.json, scores.json, best/) under {runs}")
    a = recipes[found[0]]
    for d in found[1:]:
        if recipes[d] != a:
            diff = sorted(k for k in set(a) | set(recipes[d]) if a.get(k) != recipes[d].get(k))
            raise SystemExit(
                f"--export-ensemble: {d} and {found[0]} of {runs} are different recipes ({', '.join(diff)} differ); "
                "an ensemble averages seeds of one recipe"
            )
    gated = [m.get("format") == GATED_FORMAT for m in members]
    if any(gated) and not all(gated):
        raise SystemExit(f"--export-ensemble: some runs of {runs} are gated (--nominal) and some are not")
    # Recorded relative to the working directory when inside it, so that a shipped policy's
    # provenance names no machine's absolute path.
    rel = os.path.relpath(os.path.abspath(runs))
    shown = runs if rel.startswith("..") else rel
    description = f"the mean action of {len(found)} ARS runs' best checkpoints ({', '.join(found)} of {shown})"
    source = {"runs": shown, "members": found, "trainer": "training/ars.py"}
    # Gated runs of one recipe share their nominal policy and gate, so the mean of their
    # actions is the gated policy whose rescue is the mean of their rescues.
    rescues = [m["rescue"] for m in members] if all(gated) else members
    data: Dict[str, Any] = {
        "format": ENSEMBLE_FORMAT,
        "description": description,
        "combine": "mean",
        "source": source,
        "members": rescues,
    }
    if all(gated):
        g0 = members[0]
        if any(m["nominal"] != g0["nominal"] or m["gate"] != g0["gate"] for m in members[1:]):
            raise SystemExit(f"--export-ensemble: the gated runs of {runs} have different nominal policies or gates")
        data = {
            **gated_policy_dict(
                g0["nominal"],
                data,
                g0["gate"]["threshold"],
                g0["gate"]["width"],
                source,
                f"{description}: their common nominal policy and gate, the mean of their rescues",
                g0["gate"]["feature"],
                bool(g0["gate"].get("memory", False)),
            ),
        }
    try:
        pol = policy_from_dict(data)  # refuses members trained for different envs
    except ValueError as e:
        raise SystemExit(f"--export-ensemble: {e} (members in the order {', '.join(found)})") from None
    args = parse_args(["--eval-suite", a["eval_suite"], "--validation-entries", str(a["validation_entries"])])
    val = validation_score(pol, args, dict(pol.env_kwargs))
    _write_policy(os.path.join(out, "policy.json"), data)
    scores = {"suite": a["eval_suite"], "ensemble": val, "members_best": member_best}
    write_text(os.path.join(out, "scores.json"), json.dumps(scores) + "\n")
    lines = [
        f"command: python training/ars.py --export-ensemble {out} --runs {runs}",
        f"members: {', '.join(found)} (each run's best/policy.json), action = their mean",
        f"ensemble validation score ({a['eval_suite']}): {val['mean_score']:.4f}, {val['diverged']} diverged",
        "members' best validation scores: " + ", ".join(f"{d}: {v:.4f}" for d, v in member_best.items()),
    ]
    write_text(os.path.join(out, "provenance.txt"), "\n".join(lines) + "\n")
    print(f"exported the ensemble of {len(found)} runs of {runs} (validation score {val['mean_score']:.4f}) to {out}")
    return data


def main(argv: Optional[Sequence[str]] = None) -> int:
    args = parse_args(argv)
    if args.export_best:
        export_best(args.runs, args.export_best)
        return 0
    if args.export_ensemble:
        export_ensemble(args.runs, args.export_ensemble)
        return 0
    os.makedirs(args.out, exist_ok=True)
    kwargs = env_kwargs(args)
    n_dir, n_ep = args.directions, args.episodes
    n_envs = (2 * n_dir + 2) * n_ep
    t_start, cpu_start = time.perf_counter(), time.process_time()
    samplers = args.scenario.split("+")
    weights = fault_weights(args.fault_weights)
    train = MixedRollout(samplers, n_envs, n_ep, args.num_threads, kwargs)
    venv = train.venvs[0]
    n_act = venv.single_action_space.shape[0]
    venv_steps = venv._engine.max_episode_steps  # control steps of a whole episode
    proj = projection(list(venv.observation_names), args.features)
    nominal = nominal_policy(args)
    gate = None if nominal is None else (nominal, args.gate_threshold, args.gate_width, args.gate_feature)
    memory = args.features == "history-mean+memory"
    state_path = os.path.join(args.out, "state.json")
    config = {
        "args": {
            "algo": "ars",
            "action_mode": "gains",
            "inner_controller": args.inner_controller,
            "total_timesteps": 0,
            "scenario": args.scenario,
            "obs_history": args.obs_history,
            "k0": "tuned",
            "observe_fault": args.observe_fault,
            # The leaderboard's label: "ars" (linear), "ars hidden=H" (one hidden layer),
            # " features=F" appended when the features are not the default history-mean.
            "recipe": "ars"
            + (f" hidden={args.hidden}" if args.hidden else "")
            + (f" features={args.features}" if args.features != "history-mean" else "")
            + (f" rescue gate={args.gate_threshold:g}/{args.gate_width:g}" if args.nominal else "")
            + (" peak" if args.nominal and args.gate_feature == "position_error_peak" else "")
            + (" init" if args.init else "")
            + (f" weights={args.fault_weights}" if args.fault_weights else ""),
            "reward_mode": "score",
            "seed": args.seed,
            "ars": asdict(args),
        },
        "env_kwargs": kwargs,
    }
    if os.path.exists(state_path):
        with open(state_path) as f:
            st = json.load(f)
        now = {k: v for k, v in asdict(args).items() if k not in RESUMABLE}
        # A flag added after the run was started is at its default there; a saved flag
        # this version does not know is refused.
        defaults = asdict(Args())
        unknown = set(st["args"]) - set(defaults)
        if unknown or {k: st["args"].get(k, defaults[k]) for k in now} != now:
            raise SystemExit(f"{state_path} was written with other settings; use another --out or the same flags")
        pol = Policies(
            np.array(st["mean"]), np.array(st["std"]), args.residual_bound, proj, n_act, args.hidden, gate, memory
        )
        theta = np.array(st["theta"]).reshape(pol.size)
        history, start, env_steps = st["history"], st["iteration"], st["env_steps"]
        print(f"resuming {args.out} at iteration {start}")
    elif args.init is not None:  # the exported policy's parameters and normalisation
        data = init_data(args)
        ob = data["observation"]
        dim = venv.single_observation_space.shape[0]  # a memory rescue's first D inputs
        pol = Policies(
            np.array(ob["mean"], dtype=np.float64)[:dim],
            np.sqrt(np.array(ob["var"], dtype=np.float64))[:dim],
            args.residual_bound,
            proj,
            n_act,
            args.hidden,
            gate,
            memory,
        )
        theta = init_theta(data, proj)
        if theta.size != pol.size:
            raise SystemExit(f"--init {args.init}: {theta.size} parameters, this run's policy has {pol.size}")
        history, start, env_steps = [], 0, 0
    else:
        seeds = [SEED_BASE + args.seed * 10_000_000 + 9_000_000 + j for j in range(args.normalizer_episodes)]
        obs_seen = []
        fit = MixedRollout(samplers, len(seeds), len(seeds), args.num_threads, kwargs)
        if gate is None:  # the tuned gains, a = 0
            _, env_steps, obs_seen = fit(None, np.zeros((len(seeds), 1)), seeds)
        else:  # the untrained gated policy: the nominal's actions blended with a = 0
            dim = venv.single_observation_space.shape[0]
            untrained = Policies(
                np.zeros(dim), np.ones(dim), args.residual_bound, proj, n_act, args.hidden, gate, memory
            )
            _, env_steps, obs_seen = fit(untrained, np.zeros((len(seeds), untrained.size)), seeds, collect=True)
        fit.close()
        obs_seen = obs_seen.astype(np.float64)  # float64 statistics: what state.json restores
        pol = Policies(
            obs_seen.mean(0),
            np.maximum(obs_seen.std(0), STD_FLOOR),
            args.residual_bound,
            proj,
            n_act,
            args.hidden,
            gate,
            memory,
        )
        theta = pol.initial(args.seed)
        history, start = [], 0
    source = {"algorithm": "ARS V2-t (Mania et al. 2018), training/ars.py", "seed": args.seed}
    best_score = min((h["mean_score"] for h in history), default=math.inf)
    train_gain: List[float] = []  # per iteration since the last checkpoint

    def checkpoint(it: int) -> None:
        nonlocal best_score
        data = pol.export(theta, kwargs, {**source, "iteration": it})
        val = validation_score(policy_from_dict(data), args, kwargs)
        new_best = val["mean_score"] < best_score
        gain = float(np.mean(train_gain)) if train_gain else 0.0
        train_gain.clear()
        history.append({"iteration": it, "env_steps": env_steps, **val, "new_best": new_best, "train_score_gain": gain})
        if new_best:
            best_score = val["mean_score"]
            _write_policy(os.path.join(args.out, "best", "policy.json"), data)
        _write_policy(os.path.join(args.out, "final", "policy.json"), data)
        if args.keep_checkpoints:
            _write_policy(os.path.join(args.out, "checkpoints", f"{it:04d}", "policy.json"), data)
        st = {
            "args": {k: v for k, v in asdict(args).items() if k not in RESUMABLE},
            "iteration": it,
            "env_steps": env_steps,
            "theta": theta.tolist(),
            "mean": pol.mean.tolist(),
            "std": pol.std.tolist(),
            "history": history,
        }
        write_text(
            os.path.join(args.out, "scores.json"),
            json.dumps({"suite": args.eval_suite, "evaluations": history}, indent=1) + "\n",
        )
        write_text(state_path, json.dumps(st) + "\n")
        flag = " (new best)" if new_best else ""
        print(
            f"iter {it:4d}  env steps {env_steps / 1e6:7.2f} M  {args.eval_suite} score {val['mean_score']:.4f}"
            f"  div {val['diverged']}  train gain {gain:+.4f}{flag}  |theta| {np.linalg.norm(theta):.3f}  {time.perf_counter() - t_start:.0f} s",
            flush=True,
        )

    if start == 0 and not history:
        checkpoint(0)
    for it in range(start, args.iterations):
        rng = np.random.default_rng([args.seed, it])
        deltas = rng.standard_normal((n_dir, pol.size))  # the same draws as (n_dir, A, F + 1)
        # 2N perturbed candidates, then the current policy and the untrained one (a = 0),
        # all on the same draws: the last two give the paired training-set improvement.
        cand = np.concatenate([theta + args.noise * deltas, theta - args.noise * deltas, [theta, 0 * theta]])
        if weights:
            ep_seeds = weighted_seeds(samplers, weights, args.seed, it, n_ep)
        else:
            ep_seeds = [SEED_BASE + args.seed * 10_000_000 + it * n_ep + j for j in range(n_ep)]
        ret, steps, _ = train(pol, np.repeat(cand, n_ep, axis=0), ep_seeds * (2 * n_dir + 2))
        env_steps += steps
        per_draw = ret.reshape(2 * n_dir + 2, n_ep)
        raw = per_draw.mean(1)
        train_gain.append(float(raw[-2] - raw[-1]))  # score of a = 0 minus score of theta
        r = candidate_returns(per_draw, args.draw_normalise)
        r_plus, r_minus = r[:n_dir], r[n_dir : 2 * n_dir]
        keep = np.argsort(-np.maximum(r_plus, r_minus), kind="stable")[: args.top]
        sigma = float(np.std(np.concatenate([r_plus[keep], r_minus[keep]])))
        if sigma > 0:
            step = np.tensordot(r_plus[keep] - r_minus[keep], deltas[keep], axes=1)
            theta = theta + args.step_size / (args.top * sigma) * step
        if (it + 1) % args.eval_every == 0 or it + 1 == args.iterations:
            checkpoint(it + 1)
    # The nominal budget (whole episodes: every seed of a method gets the same, so the
    # leaderboard pools them); the steps actually run (fewer where episodes diverged) beside it.
    config["args"]["total_timesteps"] = args.iterations * n_envs * venv_steps
    config["env_steps"] = env_steps
    config["wall_seconds"] = time.perf_counter() - t_start
    config["cpu_seconds"] = time.process_time() - cpu_start
    write_text(os.path.join(args.out, "config.json"), json.dumps(config, indent=1) + "\n")
    best = min(history, key=lambda h: h["mean_score"])
    print(
        f"best {args.eval_suite} score {best['mean_score']:.4f} at iteration {best['iteration']} "
        f"(untrained {history[0]['mean_score']:.4f}); {env_steps / 1e6:.1f} M env steps"
    )
    if args.eval_suites:
        cmd = [
            sys.executable,
            os.path.join(HERE, "evaluate.py"),
            "--models",
            os.path.join(args.out, "best", "policy.json"),
            "--suites",
            *args.eval_suites,
            "--baselines",
            "--out",
            os.path.join(args.out, "suites"),
        ]
        subprocess.run(cmd, check=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
