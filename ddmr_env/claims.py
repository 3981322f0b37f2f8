"""The paper's claims as measurable predicates, under each reading of its model
(docs/model.md §12 "The paper's claims").

The paper makes six qualitative claims about its simulation (Section 5, Table 3,
Figures 5-11). Each is turned into a number and a threshold here, and measured on the
paper scenario (T = 20 s, 10 ms samples) under each *reading*: where the 50 % loss of
effectiveness acts and what the velocity loops feed back, with the paper's NN tuner and
with the fixed gains K0.

Readings (``READINGS``):

* ``kinematic_loe``: the default: the fault scales the wheel speeds in the kinematics
  only; every velocity loop feeds back the dynamic model's (v, w), so none sees it.
* ``wheel_feedback``: the same fault, with ``velocity_feedback="wheels"``: ASMC and SMC
  feed back the velocities of the faulty wheels (the paper's block diagram); PID the
  dynamic model's ("unlike ASMC, the PID controller generates the control signal
  without using wheel angular velocities").
* ``torque_loe``: the preset ``paper_torque_loe``: applied torque = 0.5 × commanded, a
  fault every velocity loop sees.

Claims (``CLAIMS``; ``margin`` is the number the verdict compares with 0):

* ``rmse_x_order``: RMSE of x_r − x orders ASMC < SMC < PID (Table 3: 0.3293, 0.3852,
  0.4084). margin = min(SMC − ASMC, PID − SMC) [m].
* ``rmse_x_margins``: the margins of that ordering are of the paper's size: SMC − ASMC
  and PID − ASMC on x each within a factor 2 of Table 3's (0.0559 m and 0.0791 m).
  margin = min over the two of (log 2 − |log(ours / paper)|).
* ``rmse_y_best``: ASMC has the lowest RMSE of y_r − y (Table 3: 0.2097 vs SMC 0.2397,
  PID 0.2266). margin = min(SMC, PID) − ASMC [m].
* ``asmc_smoothest``: "SMC and PID controller have more chattering than ASMC": the
  chattering metric (mean |dτ/dt|, N m/s) of ASMC below both. margin =
  min(SMC, PID) − ASMC [N m/s].
* ``velocity_rises``: "when the fault occurs in the sixth second, linear velocity values
  increase": the mean v over [6 s, T] with the fault, relative to the same run without it
  (preset ``nominal``), for every controller: margin = min over controllers of
  (ratio − 1) − 0.01 (a rise of at least 1 %).
* ``gains_change_little``: "the change in the gain values is small": with the NN tuner,
  the largest |K/K0 − 1| over the run and the three gains below 10 %, for every
  controller. margin = 0.10 − max. Not applicable with fixed gains.
* ``pid_settles_later``: "the system with a PID controller settles into the reference
  trajectory later than the ASMC and SMC systems": the settling time (the first sample
  from which the position error stays below 0.01 m until the fault onset; the onset if
  never: the start-up transient peaks at 0.05-0.09 m on this scenario, so a wider band
  is never left) of PID later than both. margin = PID − max(ASMC, SMC) [s].

A controller whose run diverges has RMSE, chattering and settling time +inf for the
comparisons (it tracks worst), and ``velocity_rises`` uses the samples before the end.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from .env import episode_steps
from .scenario import ScenarioLike

#: Table 2's angular PID (kp, ki, kd, n) and the paper robot's (R, L, I0).
Constants = Tuple[Tuple[float, float, float, float], Tuple[float, float, float]]

CONTROLLERS = ("asmc", "smc", "pid")
GAIN_SOURCES = ("nn_tuner", "fixed")
#: reading name -> (scenario preset, extra env kwargs)
READINGS: Dict[str, Tuple[str, Dict[str, Any]]] = {
    "kinematic_loe": ("paper", {}),
    "wheel_feedback": ("paper", {"core_config": {"velocity_feedback": "wheels"}}),
    "torque_loe": ("paper_torque_loe", {}),
}
CLAIMS = (
    "rmse_x_order",
    "rmse_x_margins",
    "rmse_y_best",
    "asmc_smoothest",
    "velocity_rises",
    "gains_change_little",
    "pid_settles_later",
)
CLAIM_TEXT = {
    "rmse_x_order": "RMSE x: ASMC < SMC < PID (Table 3)",
    "rmse_x_margins": "RMSE x margins SMC − ASMC, PID − ASMC within 2× of Table 3's (0.056, 0.079 m)",
    "rmse_y_best": "RMSE y: ASMC lowest (Table 3)",
    "asmc_smoothest": "ASMC's torques smoother than SMC's and PID's",
    "velocity_rises": "linear velocity rises after the fault (≥ 1 % over the fault-free run)",
    "gains_change_little": "NN-tuned gains change little (< 10 % from K0)",
    "pid_settles_later": "PID settles into the trajectory later than ASMC and SMC",
}
#: Table 3 of the paper (NN-tuned gains): (RMSE X, RMSE Y) [m].
PAPER_TABLE3 = {"asmc": (0.3293, 0.2097), "smc": (0.3852, 0.2397), "pid": (0.4084, 0.2266)}
FAULT_ONSET = 6.0
SETTLE_BAND = 0.01
GAIN_TOLERANCE = 0.10
VELOCITY_RISE = 0.01


@dataclass
class Run:
    """One episode's metrics and 10 ms traces."""

    metrics: Dict[str, float]
    t: np.ndarray
    position_error: np.ndarray
    v: np.ndarray
    gains: np.ndarray

    @property
    def diverged(self) -> bool:
        return bool(self.metrics["diverged"])


def run(
    controller: str,
    gain_source: str,
    scenario: str,
    seed: int = 0,
    episode_seconds: float = 20.0,
    control_period: float = 0.01,
    **kwargs: Any,
) -> Run:
    """One episode of ``scenario`` (the action is ignored: zeros), sampled every
    ``control_period`` (the physics does not depend on it under a classical gain source)."""
    import gymnasium as gym  # DDMRFault-v0 is registered by the package's __init__

    steps = episode_steps(episode_seconds=episode_seconds, control_period=control_period)
    # (Any: gymnasium.make returns Env[Any, Any], whose close() is unannotated)
    env: Any = gym.make(
        "DDMRFault-v0",
        scenario=scenario,
        inner_controller=controller,
        gain_source=gain_source,
        episode_seconds=episode_seconds,
        control_period=control_period,
        max_episode_steps=steps,
        **kwargs,
    )
    zero = np.zeros(env.action_space.shape, np.float32)
    _, info = env.reset(seed=seed)
    t, err, v, k = [info["t"]], [_perr(info)], [info["velocity"][0]], [info["gains"]]
    while True:
        _, _, term, trunc, info = env.step(zero)
        t.append(info["t"])
        err.append(_perr(info))
        v.append(info["velocity"][0])
        k.append(info["gains"])
        if term or trunc:
            break
    m = dict(env.unwrapped.metrics())
    env.close()
    return Run(m, np.asarray(t), np.asarray(err), np.asarray(v), np.asarray(k, float))


def _perr(info: Mapping[str, Any]) -> float:
    p, r = info["pose"], info["ref_pose"]
    return math.hypot(r[0] - p[0], r[1] - p[1])


def settling_time(r: Run, onset: float = FAULT_ONSET, band: float = SETTLE_BAND) -> float:
    """First sample time from which the position error stays below ``band`` until
    ``onset``; ``onset`` if it never does (censored); +inf if the run diverged before."""
    pre = r.t < onset
    if r.t[-1] < onset and r.diverged:
        return math.inf
    e = r.position_error[pre]
    above = np.nonzero(e >= band)[0]
    if len(above) == 0:
        return float(r.t[0])
    last = above[-1]
    return float(r.t[pre][last + 1]) if last + 1 < len(e) else onset


def _bad(r: Run, value: float) -> float:
    return math.inf if r.diverged else value


@dataclass
class Verdict:
    claim: str
    holds: Optional[bool]  # None: not applicable
    margin: float
    detail: str


@dataclass
class Cell:
    reading: str
    gain_source: str
    runs: Dict[str, Run] = field(default_factory=dict)
    nominal: Dict[str, Run] = field(default_factory=dict)
    verdicts: Dict[str, Verdict] = field(default_factory=dict)


def _fmt(x: float, nd: int = 4) -> str:
    return "diverged" if math.isinf(x) else f"{x:.{nd}f}"


def judge(cell: Cell, k0: Tuple[float, float, float] = (2.0, 150.0, 5.0)) -> Dict[str, Verdict]:
    """The verdict of every claim on one (reading, gain source) cell."""
    R = cell.runs
    v: Dict[str, Verdict] = {}
    rx = {c: _bad(R[c], R[c].metrics["rmse_x"]) for c in CONTROLLERS}
    ry = {c: _bad(R[c], R[c].metrics["rmse_y"]) for c in CONTROLLERS}
    ch = {c: _bad(R[c], R[c].metrics["chattering"]) for c in CONTROLLERS}

    def d(vals: Dict[str, float], nd: int = 4) -> str:
        return ", ".join(f"{c.upper()} {_fmt(vals[c], nd)}" for c in CONTROLLERS)

    m = min(rx["smc"] - rx["asmc"], rx["pid"] - rx["smc"])
    v["rmse_x_order"] = Verdict("rmse_x_order", m > 0, m, d(rx))
    paper = {c: PAPER_TABLE3[c][0] - PAPER_TABLE3["asmc"][0] for c in ("smc", "pid")}
    ours = {c: rx[c] - rx["asmc"] for c in ("smc", "pid")}
    m = min(math.log(2.0) - abs(math.log(ours[c] / paper[c])) if ours[c] > 0 else -math.inf for c in ("smc", "pid"))
    v["rmse_x_margins"] = Verdict(
        "rmse_x_margins",
        m > 0,
        m,
        ", ".join(f"{c.upper()} − ASMC {_fmt(ours[c])} (paper {paper[c]:.4f})" for c in ("smc", "pid")),
    )
    m = min(ry["smc"], ry["pid"]) - ry["asmc"]
    v["rmse_y_best"] = Verdict("rmse_y_best", m > 0, m, d(ry))
    m = min(ch["smc"], ch["pid"]) - ch["asmc"]
    v["asmc_smoothest"] = Verdict("asmc_smoothest", m > 0, m, d(ch, 1) + " N m/s")

    ratio = {}
    for c in CONTROLLERS:
        f, n = R[c], cell.nominal[c]
        late_f, late_n = f.t >= FAULT_ONSET, n.t >= FAULT_ONSET
        k = min(late_f.sum(), late_n.sum())
        ratio[c] = float(np.mean(f.v[late_f][:k]) / np.mean(n.v[late_n][:k])) if k else math.nan
    m = min(ratio.values()) - 1.0 - VELOCITY_RISE
    v["velocity_rises"] = Verdict("velocity_rises", m > 0, m, "mean v after 6 s ÷ fault-free: " + d(ratio, 3))

    if cell.gain_source == "fixed":
        v["gains_change_little"] = Verdict("gains_change_little", None, math.nan, "fixed gains")
    else:
        dev = {c: float(np.max(np.abs(R[c].gains / np.asarray(k0) - 1.0))) for c in CONTROLLERS}
        m = GAIN_TOLERANCE - max(dev.values())
        v["gains_change_little"] = Verdict("gains_change_little", m > 0, m, "max abs(K/K0 − 1): " + d(dev, 4))

    st = {c: settling_time(R[c]) for c in CONTROLLERS}
    m = st["pid"] - max(st["asmc"], st["smc"])
    v["pid_settles_later"] = Verdict("pid_settles_later", m > 0 if not math.isnan(m) else False, m, d(st, 2) + " s")
    return v


def evaluate_claims(
    seed: int = 0,
    readings: Sequence[str] = tuple(READINGS),
    gain_sources: Sequence[str] = GAIN_SOURCES,
    episode_seconds: float = 20.0,
) -> List[Cell]:
    """Every claim under every reading × gain source: the cells of the claims table."""
    cells = []
    for reading in readings:
        preset, kw = READINGS[reading]
        for g in gain_sources:
            cell = Cell(reading, g)
            for c in CONTROLLERS:
                cell.runs[c] = run(c, g, preset, seed, episode_seconds, **kw)
                cell.nominal[c] = run(c, g, "nominal", seed, episode_seconds, **kw)
            cell.verdicts = judge(cell)
            cells.append(cell)
    return cells


def claims_markdown(cells: List[Cell]) -> str:
    """The claims table: one row per claim, one column per (reading, gain source)."""
    head = "| claim | " + " | ".join(f"{c.reading} / {c.gain_source}" for c in cells) + " |"
    out = [head, "|---|" + "---|" * len(cells)]
    for claim in CLAIMS:
        row = [CLAIM_TEXT[claim]]
        for c in cells:
            vd = c.verdicts[claim]
            word = "n/a" if vd.holds is None else ("**holds**" if vd.holds else "fails")
            row.append(f"{word}: {vd.detail}")
        out.append("| " + " | ".join(row) + " |")
    return "\n".join(out) + "\n"


# --- why the PID diverges under a torque LOE (docs/model.md §12) --------------------------
def table_constants() -> Constants:
    """Table 2's angular PID (kp, ki, kd, n) and the paper robot's (R, L, I0), read from
    the core (its default config and the ``paper`` preset's info)."""
    import gymnasium as gym

    from . import _core

    pid = _core.default_config()["pid"]["angular"]
    env: Any = gym.make("DDMRFault-v0", scenario="paper")
    _, info = env.reset(seed=0)
    env.close()
    params = _core.preset("paper")["params"]
    return (pid["kp"], pid["ki"], pid["kd"], pid["n"]), (params["R"], params["L"], info["params"]["I0"])


def heading_cascade_matrix(
    k: float,
    gains: Tuple[float, float, float],
    v_r: float,
    pid: Tuple[float, float, float, float],
    r_l_i0: Tuple[float, float, float],
) -> np.ndarray:
    """The heading loop linearised about straight-line tracking at speed ``v_r``
    (w_r = 0, x_e = y_e = θ_e = 0), with the angular PID under a torque LOE ``k``.

    States (y_e, θ_e, w, ∫e_w, x_f): ẏ_e = v_r θ_e, θ̇_e = −w (eq. 45 linearised);
    w_c = v_r (Ky y_e + Kθ θ_e) (eq. 46), e_w = w_c − w; u2 = Kp e_w + Ki ∫e_w +
    Kd N (e_w − x_f), ẋ_f = N (e_w − x_f) (eq. 77); ẇ = k (L/R) u2 / I0 (eq. 44 with the
    torque LOE). To first order the linear-velocity channel does not enter. Kx does not
    enter either; ``gains`` is (Kx, Ky, Kθ); ``pid`` and ``r_l_i0`` as
    [`table_constants`][ddmr_env.claims.table_constants] returns them."""
    _, ky, kth = gains
    kp, ki, kd, n = pid
    r, l, i0 = r_l_i0
    g = k * (l / r) / i0
    ew = np.array([ky * v_r, kth * v_r, -1.0, 0.0, 0.0])
    xf = np.array([0.0, 0.0, 0.0, 0.0, 1.0])
    u2 = kp * ew + ki * np.array([0.0, 0.0, 0.0, 1.0, 0.0]) + kd * n * (ew - xf)
    a = np.zeros((5, 5))
    a[0, 1] = v_r
    a[1, 2] = -1.0
    a[2] = g * u2
    a[3] = ew
    a[4] = n * (ew - xf)
    return a


def heading_cascade_growth(
    k: float, gains: Tuple[float, float, float], v_r: float, constants: Optional[Constants] = None
) -> complex:
    """The eigenvalue of [`heading_cascade_matrix`][ddmr_env.claims.heading_cascade_matrix] with the largest real part:
    positive real part = the linearised heading loop grows, at |imag| rad/s.
    ``constants``: [`table_constants`][ddmr_env.claims.table_constants]'s result (read from the core if None)."""
    pid, rli = constants or table_constants()
    e = np.linalg.eigvals(heading_cascade_matrix(k, gains, v_r, pid, rli))
    return complex(e[np.argmax(e.real)])


def inner_loop_poles(k: float, constants: Optional[Constants] = None) -> np.ndarray:
    """Poles of the angular PID loop alone (w tracking a constant w_c; states w, ∫e_w,
    x_f) under a torque LOE ``k``."""
    (kp, ki, kd, n), (r, l, i0) = constants or table_constants()
    g = k * (l / r) / i0
    ew = np.array([-1.0, 0.0, 0.0])
    xf = np.array([0.0, 0.0, 1.0])
    u2 = kp * ew + ki * np.array([0.0, 1.0, 0.0]) + kd * n * (ew - xf)
    a = np.stack([g * u2, ew, n * (ew - xf)])
    return np.linalg.eigvals(a)


def heading_error_trace(
    controller: str,
    scenario: ScenarioLike,
    k0: Optional[Tuple[float, float, float]] = None,
    seed: int = 0,
    episode_seconds: float = 20.0,
) -> Tuple[np.ndarray, np.ndarray, Dict[str, Any]]:
    """(t, θ_e, metrics) of one fixed-gain episode at 10 ms samples; ``k0`` overrides K0."""
    import gymnasium as gym

    kw: Dict[str, Any] = {} if k0 is None else {"core_config": {"k0": list(k0)}}
    steps = episode_steps(episode_seconds=episode_seconds, control_period=0.01)
    env: Any = gym.make(
        "DDMRFault-v0",
        scenario=scenario,
        inner_controller=controller,
        gain_source="fixed",
        control_period=0.01,
        episode_seconds=episode_seconds,
        max_episode_steps=steps,
        **kw,
    )
    zero = np.zeros(env.action_space.shape, np.float32)
    _, info = env.reset(seed=seed)
    t, th = [info["t"]], [info["errors"][2]]
    while True:
        _, _, term, trunc, info = env.step(zero)
        t.append(info["t"])
        th.append(info["errors"][2])
        if term or trunc:
            break
    m = dict(env.unwrapped.metrics())
    env.close()
    return np.asarray(t), np.asarray(th), m


def pid_divergence_facts(seed: int = 0) -> Dict[str, Any]:
    """The numbers behind docs/model.md §12's explanation of the PID's divergence under
    ``paper_torque_loe`` with K0: linear growth rates, the simulated limit cycle, the
    divergence time, and the tuned PID gains for contrast."""
    from .baselines import tuned_gains

    const = table_constants()
    k0 = (2.0, 150.0, 5.0)
    tuned = tuned_gains("pid")
    v_range = (1.0, math.sqrt(2.0))  # the paper path's v_r = √(1 + cos² t)
    facts: Dict[str, Any] = {"k0": k0, "tuned": tuned, "v_r": v_range, "inner_poles": {}, "growth": {}, "sim": {}}
    for k in (1.0, 0.5, 0.2):
        facts["inner_poles"][k] = inner_loop_poles(k, const)
        for name, g in (("k0", k0), ("tuned", tuned)):
            facts["growth"][(name, k)] = [heading_cascade_growth(k, g, v, const) for v in v_range]
    for c in CONTROLLERS:
        t, th, m = heading_error_trace(c, "nominal", seed=seed)
        facts["sim"][("nominal", c)] = {
            "max_theta_e_2_6": float(np.max(np.abs(th[(t >= 2) & (t < 6)]))),
            "diverged": bool(m["diverged"]),
        }
    overrides: Tuple[Tuple[str, Optional[Tuple[float, float, float]]], ...] = (("k0", None), ("tuned", tuned))
    for name, k0_override in overrides:
        t, th, m = heading_error_trace("pid", "paper_torque_loe", k0=k0_override, seed=seed)
        late = (t >= 6) & (t < 10)
        facts["sim"][("paper_torque_loe", name)] = {
            "max_theta_e_2_6": float(np.max(np.abs(th[(t >= 2) & (t < 6)]))),
            "max_theta_e_6_10": float(np.max(np.abs(th[late]))) if late.any() else math.nan,
            "diverged": bool(m["diverged"]),
            "end": float(t[-1]),
            "rmse_x": m["rmse_x"],
        }
    # The limit cycle's frequency: the dominant line of θ_e over [1, 6) s without fault.
    t, th, _ = heading_error_trace("pid", "nominal", seed=seed)
    x = th[(t >= 1) & (t < 6)]
    x = (x - x.mean()) * np.hanning(len(x))
    f = np.fft.rfftfreq(len(x), 0.01)
    facts["limit_cycle_hz"] = float(f[1 + np.argmax(np.abs(np.fft.rfft(x))[1:])])
    return facts
