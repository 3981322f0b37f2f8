"""The ddmr closed loop in JAX: ``jax.vmap`` over robots, ``lax.scan`` over physics steps.

A straightforward JAX implementation of the loop the Rust batch steps, written from
docs/model.md (equation numbers are the paper's), for the speed comparison of issue 11
(benchmarks/bench_env.py, "JAX" rows). It mirrors benchmarks/pure_python_loop.py, restricted
to what that comparison needs:

  * ASMC velocity loop (eq. 65-76, Lyapunov sign of the adaptive law, Proj() at the
    bounds, estimates clamped after every step), fixed kinematic gains K0 = (2, 150, 5)
    (eq. 46, with the exact analytic v̇_c, ẇ_c of docs/model.md §5);
  * kinematic loss of effectiveness (eq. 11-12) from the fault onset, disturbance
    Δ_i = a_i sin(ω_i t + φ_i) on (u1, u2), L/R on u2 (§7), no torque limit, no sensor noise;
  * sinusoid reference x_r = speed·t, y_r = A (sin(ωt + φ) − sin φ) with its unicycle
    feed-forward (§3); classical RK4 at 1 ms, float64;
  * Table 3's RMSE of x_r − x and y_r − y, sampled every 10 ms including t = 0.

Every robot carries its own scenario values (initial pose, fault k_R, k_L and onset,
reference and disturbance parameters), so the vmapped body does per-robot work as the Rust
batch does; ``paper_robots`` fills them with the paper's scenario, ``varied_robots`` draws
around it. The state per robot is the Rust core's first nine components
(x, y, θ, v, w, ∫e_v, ∫e_w, γ̂, α̂; the PID filter states are zero under ASMC).

Usage:
    python benchmarks/jax_loop.py --check            # 20 s paper episode + varied robots vs _core.Sim
    python benchmarks/jax_loop.py --time 1 64 1024   # ns per physics step per robot
    python benchmarks/jax_loop.py --worker           # bench_env.py's timing subprocess (JSON lines)

JAX is an optional benchmark dependency (``pip install -e .[bench]`` or
benchmarks/requirements.txt); nothing in the package or the test suite needs it.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from dataclasses import dataclass, field
from typing import List, Optional, Sequence

import numpy as np

from ddmr_env._optional import missing

try:
    import jax
    import tyro
except ImportError as e:
    raise missing("jax and tyro", "bench", "benchmarks/jax_loop.py") from e


# float64 everywhere, as the Rust core (a process-wide switch: this is a stand-alone script).
jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
from jax import lax  # noqa: E402

#: Batch sizes timed by default (``--time``, ``--sizes``): bench_env.py's JAX rows.
SIZES = [1, 64, 1024, 4096]


@dataclass
class Args:
    check: bool = False
    """agreement with _core.Sim over a full episode (RMSE and final state, per robot)"""
    robots: int = 8
    """--check: robots in the batch (robot 0 is the paper's, the others varied around it)"""
    seconds: float = 20.0
    """--check: episode length [s]"""
    time: List[int] = field(default_factory=lambda: list(SIZES))
    """batch sizes to time, ns per physics step per robot (what runs without --check, --worker)"""
    worker: bool = False
    """bench_env.py's timing subprocess (JSON lines on stdout, commands on stdin)"""
    sizes: List[int] = field(default_factory=lambda: list(SIZES))
    """--worker: batch sizes to compile"""
    seed: int = 0
    """seeds the varied robots (--check) and the timed batches' scenario values"""


def parse_args(argv: Optional[Sequence[str]] = None) -> Args:
    """``Args`` from the command line (tyro: every field is a ``--flag``, its docstring the help)."""
    return tyro.cli(Args, args=argv, description=__doc__.split("\n\n")[0])


# ---------------------------------------------------------------------------------
# docs/model.md §1: robot parameters (Table 1) and what derives from them (eq. 26, 27, 44)
# ---------------------------------------------------------------------------------
MC, MW, R, L, D = 17.0, 0.5, 0.095, 0.24, 0.05
IC, IM, IW = 0.537, 0.0011, 0.0023
M = MC + 2.0 * MW  # eq. 26
I = IC + MC * D * D + 2.0 * MW * L * L + 2.0 * IM  # eq. 27
M0 = M + 2.0 * IW / (R * R)  # eq. 44
I0 = I + 2.0 * L * L * IW / (R * R)  # eq. 44
MCD = MC * D
U2_GAIN = L / R  # §7: L/R on u2
INV_R, INV_M0, INV_I0, R_OVER_2L = 1.0 / R, 1.0 / M0, 1.0 / I0, 0.5 * R / L

# §5: the fixed kinematic gains K0
KX, KY, KTH = 2.0, 150.0, 5.0

# §6: ASMC constants, projection bounds and initial estimates
BETA, K1, K2, EPS, A_RATE, B_RATE, ETA1, ETA2 = 5.0, 0.171, 0.171, 0.05, 0.5, 0.5, 4.0, 4.0
INV_EPS = 1.0 / EPS
GAMMA_LO, GAMMA_HI = 17.51 * R, 37.51 * R
ALPHA_LO, ALPHA_HI = 0.57 * R / L, 4.57 * R / L
GAMMA0, ALPHA0 = M0 * R, I0 * R / L

DT = 1e-3  # RK4 step [s]
METRIC_EVERY = 10  # physics steps between Table 3 samples (10 ms)
EPISODE_STEPS = 20_000  # 20 s

# Per-robot scenario values, in this order (one row per robot in `robots` arrays).
FIELDS = (
    "x0",
    "y0",
    "theta0",
    "k_R",
    "k_L",
    "onset",
    "ref_amplitude",
    "ref_omega",
    "ref_speed",
    "ref_phase",
    "dist_a1",
    "dist_a2",
    "dist_w1",
    "dist_w2",
    "dist_p1",
    "dist_p2",
)
PAPER = dict(
    x0=0.0,
    y0=0.0,
    theta0=0.0,
    k_R=0.5,
    k_L=0.5,
    onset=6.0,
    ref_amplitude=1.0,
    ref_omega=1.0,
    ref_speed=1.0,
    ref_phase=0.0,
    dist_a1=0.25,
    dist_a2=0.75,
    dist_w1=3.0,
    dist_w2=2.0,
    dist_p1=0.0,
    dist_p2=math.pi / 2,  # Δ2 = 0.75 cos 2t = 0.75 sin(2t + π/2)
)


def paper_robots(n: int) -> np.ndarray:
    """(n, len(FIELDS)): n copies of the paper scenario."""
    return np.tile(np.array([PAPER[f] for f in FIELDS], np.float64), (n, 1))


def varied_robots(n: int, seed: int = 0) -> np.ndarray:
    """(n, len(FIELDS)): robot 0 is the paper's, the others start up to 0.3 m / 0.3 rad off
    the origin, with k_R, k_L ~ U[0.3, 0.9], onset ~ U[2, 14] s, reference amplitude,
    frequency and speed within ±20 % and a random phase, disturbance amplitudes ×U[0, 2]
    and random phases (the `random` sampler's spirit, on the paper's sinusoid)."""
    rng = np.random.default_rng(seed)
    p = paper_robots(n)
    col = {f: i for i, f in enumerate(FIELDS)}
    m = n - 1
    if m > 0:
        p[1:, col["x0"]] = rng.uniform(-0.3, 0.3, m)
        p[1:, col["y0"]] = rng.uniform(-0.3, 0.3, m)
        p[1:, col["theta0"]] = rng.uniform(-0.3, 0.3, m)
        p[1:, col["k_R"]] = rng.uniform(0.3, 0.9, m)
        p[1:, col["k_L"]] = rng.uniform(0.3, 0.9, m)
        p[1:, col["onset"]] = rng.uniform(2.0, 14.0, m)
        for f in ("ref_amplitude", "ref_omega", "ref_speed"):
            p[1:, col[f]] *= rng.uniform(0.8, 1.2, m)
        p[1:, col["ref_phase"]] = rng.uniform(0.0, 2 * math.pi, m)
        p[1:, col["dist_a1"]] *= rng.uniform(0.0, 2.0, m)
        p[1:, col["dist_a2"]] *= rng.uniform(0.0, 2.0, m)
        p[1:, col["dist_p1"]] = rng.uniform(0.0, 2 * math.pi, m)
        p[1:, col["dist_p2"]] = rng.uniform(0.0, 2 * math.pi, m)
    return p


def rust_scenario_json(row: np.ndarray) -> str:
    """The Rust core's scenario JSON of one robot row: its preset `paper` with this row's
    values (robot parameters, sensors and torque limit stay the paper's)."""
    from ddmr_env import _core

    v = dict(zip(FIELDS, (float(x) for x in row)))
    overrides = {
        "reference": {
            "kind": "sinusoid",
            "amplitude": v["ref_amplitude"],
            "omega": v["ref_omega"],
            "speed": v["ref_speed"],
            "phase": v["ref_phase"],
            "literal": False,
        },
        "fault": {"kind": "kinematic_loe", "k_R": v["k_R"], "k_L": v["k_L"], "onset": v["onset"]},
        "disturbance": {
            "amplitude": [v["dist_a1"], v["dist_a2"]],
            "frequency": [v["dist_w1"], v["dist_w2"]],
            "phase": [v["dist_p1"], v["dist_p2"]],
        },
        "initial_state": {"x": v["x0"], "y": v["y0"], "theta": v["theta0"], "v": 0.0, "w": 0.0},
    }
    return _core.scenario_with_overrides(_core.preset_json("paper"), json.dumps(overrides))


# ---------------------------------------------------------------------------------
# One robot: exogenous signals, right-hand side, RK4 step (vmapped below)
# ---------------------------------------------------------------------------------
def exogenous(p, t):
    """Reference (§3, unicycle feed-forward of the sinusoid) and disturbance (§7) at t:
    (x_r, y_r, cos θ_r, sin θ_r, v_r, w_r, v̇_r, ẇ_r, Δ1, Δ2). `p`: one robot's values,
    a tuple in the order of FIELDS."""
    a, om, speed, ph = p[6], p[7], p[8], p[9]
    s = jnp.sin(om * t + ph)
    c = jnp.cos(om * t + ph)
    # path derivatives: ṗ = (speed, A ω cos), p̈ = (0, −A ω² sin), p⃛ = (0, −A ω³ cos)
    d1x, d1y = speed, a * om * c
    d2y = -a * om * om * s
    d3y = -a * om * om * om * c
    v2 = d1x * d1x + d1y * d1y
    v = jnp.sqrt(v2)
    cross = d1x * d2y  # ẋÿ − ẏẍ with ẍ = 0
    dot = d1y * d2y  # ẋẍ + ẏÿ with ẍ = 0
    cross_dot = d1x * d3y
    return (
        speed * t,
        a * (s - jnp.sin(ph)),
        d1x / v,
        d1y / v,
        v,
        cross / v2,
        dot / v,
        (cross_dot * v2 - 2.0 * cross * dot) / (v2 * v2),
        p[10] * jnp.sin(p[12] * t + p[14]),
        p[11] * jnp.sin(p[13] * t + p[15]),
    )


def rhs(y, ex, kr, kl):
    """dy/dt of the closed loop (§4-7) for one robot; kr, kl: wheel effectiveness held
    over the step (1 when healthy); y and the result are (9,) arrays."""
    x, yy, th, v, w, iev, iew, gam, alp = (y[i] for i in range(9))
    xr, yr, cr, sr, vr, wr, vr_dot, wr_dot, d1, d2 = ex
    s, c = jnp.sin(th), jnp.cos(th)
    # eq. 11-12: the faulty wheels drive the kinematics only
    a = kr * ((v + L * w) * INV_R)
    b = kl * ((v - L * w) * INV_R)
    vk = 0.5 * R * (a + b)
    wk = R_OVER_2L * (a - b)
    xd, yd, thd = vk * c, vk * s, wk
    # eq. 45: tracking error in the robot frame (θ_e through cos/sin of θ_r and θ)
    dx, dy = xr - x, yr - yy
    xe = c * dx + s * dy
    ye = -s * dx + c * dy
    sin_the = sr * c - cr * s
    cos_the = cr * c + sr * s
    # eq. 46 and its exact time derivative along the loop (§5)
    vc = vr * cos_the + KX * xe
    wc = wr + vr * (KY * ye + KTH * sin_the)
    dxd = vr * cr - xd
    dyd = vr * sr - yd
    xe_dot = thd * ye + c * dxd + s * dyd
    ye_dot = -thd * xe - s * dxd + c * dyd
    the_dot = wr - thd
    vc_dot = vr_dot * cos_the - vr * sin_the * the_dot + KX * xe_dot
    wc_dot = wr_dot + vr_dot * (KY * ye + KTH * sin_the) + vr * (KY * ye_dot + KTH * cos_the * the_dot)
    # eq. 64-69: velocity errors, PI sliding surfaces, φ
    ev, ew = vc - v, wc - w
    s1, s2 = ev + BETA * iev, ew + BETA * iew
    phi1, phi2 = vc_dot + BETA * ev, wc_dot + BETA * ew
    # eq. 73-74: adaptive law, Lyapunov sign, Proj() stops outward motion at the bounds
    r1, r2 = A_RATE * s1 * phi1, B_RATE * s2 * phi2
    dgam = jnp.where(((gam >= GAMMA_HI) & (r1 > 0.0)) | ((gam <= GAMMA_LO) & (r1 < 0.0)), 0.0, r1)
    dalp = jnp.where(((alp >= ALPHA_HI) & (r2 > 0.0)) | ((alp <= ALPHA_LO) & (r2 < 0.0)), 0.0, r2)
    # eq. 76 with the clamped estimates
    g = jnp.clip(gam, GAMMA_LO, GAMMA_HI)
    al = jnp.clip(alp, ALPHA_LO, ALPHA_HI)
    u1 = g * (phi1 + K1 * s1 + ETA1 * jnp.tanh(s1 * INV_EPS))
    u2 = al * (phi2 + K2 * s2 + ETA2 * jnp.tanh(s2 * INV_EPS))
    # eq. 37 to wheel torques and back, the disturbance on (u1, u2), eq. 44 with L/R on u2
    tau_r, tau_l = 0.5 * (u1 + u2), 0.5 * (u1 - u2)
    u1a = (tau_r + tau_l) + d1
    u2a = (tau_r - tau_l) + d2
    v_dot = (u1a * INV_R + MCD * w * w) * INV_M0
    w_dot = (U2_GAIN * u2a - MCD * w * v) * INV_I0
    # One (9,) array, not a tuple of nine scalars: vmapped, XLA:CPU then emits one fusion
    # per stage output instead of one per component, each re-computing the shared sin θ,
    # cos θ, tanh (measured: 2-4x slower as a tuple; jax 0.10, see bench_env.py's JAX notes).
    return jnp.stack([xd, yd, thd, v_dot, w_dot, ev, ew, dgam, dalp])


def physics_step(carry, p, n):
    """One RK4 step of one robot from step index n (t = n·dt), plus its Table 3 sample.
    carry = (state (9,), exogenous signals at t, (Σ e_x², Σ e_y²)); p: the robot's
    values (FIELDS)."""
    y, ex0, (sx, sy) = carry
    t0 = n * DT
    t1 = (n + 1.0) * DT
    active = t0 >= p[5]  # the fault flag is held over the step
    kr = jnp.where(active, p[3], 1.0)
    kl = jnp.where(active, p[4], 1.0)
    exh = exogenous(p, t0 + 0.5 * DT)
    ex1 = exogenous(p, t1)
    h2 = 0.5 * DT
    k1 = rhs(y, ex0, kr, kl)
    k2 = rhs(y + h2 * k1, exh, kr, kl)
    k3 = rhs(y + h2 * k2, exh, kr, kl)
    k4 = rhs(y + DT * k3, ex1, kr, kl)
    y1 = y + DT / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    # §6: keep the estimates inside their projection bounds
    y1 = y1.at[7].set(jnp.clip(y1[7], GAMMA_LO, GAMMA_HI))
    y1 = y1.at[8].set(jnp.clip(y1[8], ALPHA_LO, ALPHA_HI))
    sample = ((n + 1.0) % METRIC_EVERY) == 0.0
    ex_, ey_ = ex1[0] - y1[0], ex1[1] - y1[1]
    sx = sx + jnp.where(sample, ex_ * ex_, 0.0)
    sy = sy + jnp.where(sample, ey_ * ey_, 0.0)
    return (y1, ex1, (sx, sy))


def initial_carry(robots):
    """The batch's carry at t = 0: state at the initial pose, at rest, γ̂(0) = m0 R,
    α̂(0) = I0 R / L; the first Table 3 sample (t = 0)."""

    def one(p):
        y = jnp.array([p[0], p[1], p[2], 0.0, 0.0, 0.0, 0.0, GAMMA0, ALPHA0])
        ex = exogenous(p, 0.0)
        return (y, ex, ((ex[0] - p[0]) ** 2, (ex[1] - p[1]) ** 2))

    return jax.vmap(one)(columns(robots))


def columns(robots):
    """(N, len(FIELDS)) values -> a tuple of (N,) arrays, one per field."""
    r = jnp.asarray(robots)
    return tuple(r[:, i] for i in range(len(FIELDS)))


def make_rollout(steps: int):
    """A jitted fn(carry, robots, n0) -> carry advancing every robot by `steps` physics
    steps from step index n0: ``lax.scan`` over steps of the ``jax.vmap`` of one step."""
    batched = jax.vmap(physics_step, in_axes=(0, 0, None))

    def rollout(carry, robots, n0):
        def body(c, n):
            return batched(c, robots, n), None

        ns = n0 + jnp.arange(steps, dtype=jnp.float64)
        return lax.scan(body, carry, ns)[0]

    return jax.jit(rollout)


def run_episode(robots, steps: int = EPISODE_STEPS) -> dict:
    """All robots for `steps` physics steps from t = 0: final states (N, 9) and RMSEs."""
    carry = make_rollout(steps)(initial_carry(robots), columns(robots), 0.0)
    y, _, (sx, sy) = jax.device_get(carry)
    n_samples = 1 + steps // METRIC_EVERY
    return {"state": np.asarray(y), "rmse_x": np.sqrt(sx / n_samples), "rmse_y": np.sqrt(sy / n_samples)}


# ---------------------------------------------------------------------------------
# Agreement with the Rust core
# ---------------------------------------------------------------------------------
def rust_episode(scenario: str, seconds: float) -> dict:
    """One robot in ``ddmr_env._core.Sim`` (ASMC, gain_source fixed), `seconds` long;
    `scenario` is a preset name or a scenario JSON (``rust_scenario_json``)."""
    from ddmr_env import _core

    cfg = json.dumps({"inner_controller": "asmc", "gain_source": "fixed", "episode_seconds": seconds})
    sim = _core.Sim(cfg, scenario)
    sim.reset(0)
    m = sim.run_episode([0.0, 0.0, 0.0])
    return {"state": np.array(sim.state()[:9]), "rmse_x": m["rmse_x"], "rmse_y": m["rmse_y"], "time": sim.time}


def agreement(n_robots: int = 8, seconds: float = 20.0, seed: int = 0) -> dict:
    """JAX (one vmapped batch: the paper robot and n_robots − 1 varied ones) against one
    Rust Sim per robot (robot 0 against the preset "paper" itself): the largest relative RMSE difference and the largest absolute
    final-state difference (pose [m, rad], velocities, integrals, estimates)."""
    robots = varied_robots(n_robots, seed)
    steps = int(round(seconds / DT))
    jx = run_episode(robots, steps)
    worst_rmse, worst_state, per_robot = 0.0, 0.0, []
    for i, row in enumerate(robots):
        rs = rust_episode("paper" if i == 0 else rust_scenario_json(row), seconds)
        if abs(rs["time"] - seconds) > 1e-9:
            raise RuntimeError(f"robot {i}: the Rust episode ended at {rs['time']} s (diverged?)")
        rel = max(abs(jx[k][i] - rs[k]) / abs(rs[k]) for k in ("rmse_x", "rmse_y"))
        dstate = float(np.max(np.abs(jx["state"][i] - rs["state"])))
        worst_rmse, worst_state = max(worst_rmse, rel), max(worst_state, dstate)
        per_robot.append(
            {
                "robot": i,
                "rmse_x": (float(jx["rmse_x"][i]), rs["rmse_x"]),
                "rmse_y": (float(jx["rmse_y"][i]), rs["rmse_y"]),
                "rmse_rel_diff": rel,
                "state_max_abs_diff": dstate,
            }
        )
    return {
        "robots": n_robots,
        "seconds": seconds,
        "rmse_rel": worst_rmse,
        "state_abs": worst_state,
        "per_robot": per_robot,
    }


# ---------------------------------------------------------------------------------
# Timing
# ---------------------------------------------------------------------------------
class Timer:
    """One batch size: a compiled rollout of `steps` physics steps, chained call after
    call (the state continues; back to t = 0 after a 20 s episode), compile excluded."""

    def __init__(self, n: int, steps: int, seed: int = 0):
        self.n, self.steps = n, steps
        values = varied_robots(n, seed)
        self.robots = columns(values)
        self.fn = make_rollout(steps)
        self.carry0 = initial_carry(values)
        self.carry, self.n0 = self.carry0, 0
        t = time.perf_counter()
        self.call()  # compile + first run
        self.compile_s = time.perf_counter() - t

    def call(self):
        if self.n0 + self.steps > EPISODE_STEPS:
            self.carry, self.n0 = self.carry0, 0
        self.carry = self.fn(self.carry, self.robots, float(self.n0))
        jax.block_until_ready(self.carry)
        self.n0 += self.steps

    def block(self, calls: int) -> tuple[float, float]:
        """(ns per physics step per robot, process CPU seconds per wall second) of `calls`
        timed calls."""
        c0, t0 = os.times(), time.perf_counter()
        for _ in range(calls):
            self.call()
        wall = time.perf_counter() - t0
        c1 = os.times()
        cpu = (c1.user + c1.system) - (c0.user + c0.system)
        return wall * 1e9 / (calls * self.steps * self.n), cpu / wall


def steps_for(n: int) -> int:
    """Scan length per call: long enough that the per-call dispatch is amortised, short
    enough that a call at N = 4096 stays well under a second."""
    return int(min(2000, max(200, 400_000 // n)))


def elementwise_ns(fn, n: int = 1024, steps: int = 1000) -> float:
    """ns per element of one XLA elementwise op (``lax.scan`` of `fn` over an (n,) float64
    array), compile excluded: what the loop's trigonometry costs on this backend."""
    f = jax.jit(lambda y: lax.scan(lambda c, _: (fn(c), None), y, None, length=steps)[0])
    y = f(jnp.linspace(0.1, 1.0, n)).block_until_ready()
    t = time.perf_counter()
    for _ in range(3):
        y = f(y).block_until_ready()
    return (time.perf_counter() - t) * 1e9 / (3 * steps * n)


def worker(sizes, seed: int) -> None:
    """bench_env.py's subprocess: compile one Timer per N, print a ready line, then answer
    requests "N calls" (one per stdin line) with a JSON line {ns, cpu_per_wall}. Compiled
    executables are kept in JAX's persistent cache under target/ (a rerun skips most of
    the 5-10 s compile per N; the timed blocks never include it)."""
    cache = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "target", "jax-cache")
    jax.config.update("jax_compilation_cache_dir", os.path.normpath(cache))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
    timers = {n: Timer(n, steps_for(n), seed) for n in sizes}
    try:
        affinity = sorted(os.sched_getaffinity(0))
    except AttributeError:
        affinity = []
    ready = {
        "ready": True,
        "jax": jax.__version__,
        "devices": len(jax.devices()),
        "affinity": affinity,
        "xla_flags": os.environ.get("XLA_FLAGS", ""),
        "compile_s": {n: t.compile_s for n, t in timers.items()},
        "steps": {n: t.steps for n, t in timers.items()},
        "sin_ns": elementwise_ns(lambda y: jnp.sin(y) + 0.5),
        "tanh_ns": elementwise_ns(lambda y: jnp.tanh(y) + 0.5),
    }
    print(json.dumps(ready), flush=True)
    for line in sys.stdin:
        parts = line.split()
        if not parts:
            continue
        if parts[0] == "quit":
            break
        n, calls = int(parts[0]), int(parts[1])
        if calls == 0:
            # calibration: seconds per call
            t = time.perf_counter()
            timers[n].call()
            print(json.dumps({"n": n, "s_per_call": time.perf_counter() - t}), flush=True)
            continue
        ns, cpu = timers[n].block(calls)
        print(json.dumps({"n": n, "ns": ns, "cpu_per_wall": cpu}), flush=True)


def main(argv: Optional[Sequence[str]] = None) -> int:
    args = parse_args(argv)
    if args.worker:
        worker(args.sizes, args.seed)
        return 0
    if args.check:
        a = agreement(args.robots, args.seconds, args.seed)
        for r in a["per_robot"]:
            print(
                f"robot {r['robot']}: rmse_x JAX {r['rmse_x'][0]:.15e} Rust {r['rmse_x'][1]:.15e}; "
                f"rmse_y JAX {r['rmse_y'][0]:.15e} Rust {r['rmse_y'][1]:.15e}; "
                f"final state max |diff| {r['state_max_abs_diff']:.2e}"
            )
        print(
            f"{a['robots']} robots, {a['seconds']:g} s: max relative RMSE difference {a['rmse_rel']:.2e}, "
            f"max absolute final-state difference {a['state_abs']:.2e}"
        )
        return 0
    for n in args.time or SIZES:
        t = Timer(n, steps_for(n), args.seed)
        probe = time.perf_counter()
        t.call()
        calls = max(1, int(round(0.5 / (time.perf_counter() - probe))))
        ns = sorted(t.block(calls)[0] for _ in range(3))
        print(f"N = {n:5d}: {ns[1]:.1f} ns per physics step per robot (median of 3; compile {t.compile_s:.1f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
