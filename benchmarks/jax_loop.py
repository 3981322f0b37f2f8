"""The ddmr closed loop in JAX, written to be as fast as JAX gets on a CPU: the speed peer of
the native batch (benchmarks/bench_env.py, section 7).

The loop is the one the Rust batch steps on the paper scenario, written from docs/model.md
(equation numbers are the paper's): ASMC velocity loop (eq. 65-76, Lyapunov sign of the
adaptive law, Proj() at the bounds, estimates clamped after every step), fixed kinematic
gains K0 = (2, 150, 5) (eq. 46 with the exact analytic v̇_c, ẇ_c of §5), kinematic loss of
effectiveness (eq. 11-12) from the fault onset, disturbance Δ_i = a_i sin(ω_i t + φ_i) on
(u1, u2), L/R on u2 (§7), no torque limit, no sensor noise, the sinusoid reference with its
unicycle feed-forward (§3), classical RK4 at 1 ms, float64, Table 3's RMSE sampled every
10 ms including t = 0. The state per robot is the Rust core's first nine components
(x, y, θ, v, w, ∫e_v, ∫e_w, γ̂, α̂).

Two variants (``--variant``), both ``jax.jit`` of a ``lax.scan`` over 10-step iterations,
each iteration's ten RK4 steps unrolled, the robots as (N,) arrays (what ``vmap`` produces,
written directly so the fusion is visible):

  * ``per-instant``: every robot has the paper's reference and disturbance (its own initial
    pose and fault), so the exogenous signals (reference point, heading, feed-forward and
    its derivatives, disturbance torques) are evaluated once per RK4 node time, three nodes
    per step (t, t + h/2, t + h; the h/2 node is shared by stages 2 and 3), for all robots,
    as a table per call that the scan reads;
  * ``per-robot``: every robot its own reference and disturbance parameters, the phases'
    sin/cos once per iteration and advanced to the following nodes by rotation with the
    robot's precomputed (sin, cos)(ω h/2).

What makes them fast (``Formulation``, each choice switchable to measure it): XLA:CPU's
float64 sin/cos/exp are per-element library calls, so sin/cos/exp are written here from
multiplies, adds, one rounding and bit operations (``sincos``, ``exp``: Cody-Waite reduction
and a polynomial, within about one ulp), which XLA vectorises inside the fusion; tanh is
1 − 2/(e^{2x} + 1) through that exp; sin θ and cos θ of the RK4 stages come from the
step start's by angle addition (θ + δ with a small δ, no range reduction), sin θ_e and
cos θ_e from the angle-difference identities (no wrapped angle, no trigonometry); the
model's constants are folded (eq. 44); the carry's buffers are donated.

Usage:
    python benchmarks/jax_loop.py --check               # both variants vs _core.Sim, 20 s
    python benchmarks/jax_loop.py --time 1 64 1024      # ns per physics step per robot
    python benchmarks/jax_loop.py --primitives          # ns per element of sin/cos/exp/tanh
    python benchmarks/jax_loop.py --worker              # bench_env.py's timing subprocess

Agreement is not bitwise (different sin/cos/exp, different operation order): ``--check``
prints the largest RMSE and final-state differences against the Rust core, robot by robot.
JAX is an optional benchmark dependency (``pip install -e .[bench]`` or
benchmarks/requirements.txt); nothing in the package or the test suite needs it.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from dataclasses import dataclass, field, replace
from fractions import Fraction
from typing import Any, List, Literal, NamedTuple, Optional, Sequence, Tuple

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

#: Batch sizes timed by default (``--time``, ``--sizes``).
SIZES = [1, 64, 1024, 4096]
EXO_VARIANTS = ("per-instant", "per-robot")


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
# eq. 44 folded: v̇ = u1a·V_U + V_WW·w², ẇ = u2a·W_U − W_WV·w·v
V_U, V_WW = 1.0 / (R * M0), MCD / M0
W_U, W_WV = U2_GAIN / I0, MCD / I0

# §5: the fixed kinematic gains K0
KX, KY, KTH = 2.0, 150.0, 5.0

# §6: ASMC constants, projection bounds and initial estimates
BETA, K1, K2, EPS, A_RATE, B_RATE, ETA1, ETA2 = 5.0, 0.171, 0.171, 0.05, 0.5, 0.5, 4.0, 4.0
INV_EPS = 1.0 / EPS
GAMMA_LO, GAMMA_HI = 17.51 * R, 37.51 * R
ALPHA_LO, ALPHA_HI = 0.57 * R / L, 4.57 * R / L
GAMMA0, ALPHA0 = M0 * R, I0 * R / L

DT = 1e-3  # RK4 step [s]
H2 = 0.5 * DT
DT6 = DT / 6.0
METRIC_EVERY = 10  # physics steps between Table 3 samples (10 ms): one scan iteration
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
COL = {f: i for i, f in enumerate(FIELDS)}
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
#: the fields the per-instant variant shares between all robots (reference, disturbance)
SHARED = FIELDS[6:]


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
    m = n - 1
    if m > 0:
        p[1:, COL["x0"]] = rng.uniform(-0.3, 0.3, m)
        p[1:, COL["y0"]] = rng.uniform(-0.3, 0.3, m)
        p[1:, COL["theta0"]] = rng.uniform(-0.3, 0.3, m)
        p[1:, COL["k_R"]] = rng.uniform(0.3, 0.9, m)
        p[1:, COL["k_L"]] = rng.uniform(0.3, 0.9, m)
        p[1:, COL["onset"]] = rng.uniform(2.0, 14.0, m)
        for f in ("ref_amplitude", "ref_omega", "ref_speed"):
            p[1:, COL[f]] *= rng.uniform(0.8, 1.2, m)
        p[1:, COL["ref_phase"]] = rng.uniform(0.0, 2 * math.pi, m)
        p[1:, COL["dist_a1"]] *= rng.uniform(0.0, 2.0, m)
        p[1:, COL["dist_a2"]] *= rng.uniform(0.0, 2.0, m)
        p[1:, COL["dist_p1"]] = rng.uniform(0.0, 2 * math.pi, m)
        p[1:, COL["dist_p2"]] = rng.uniform(0.0, 2 * math.pi, m)
    return p


def paper_fault_robots(n: int, seed: int = 0) -> np.ndarray:
    """(n, len(FIELDS)): the paper's reference and disturbance for every robot (what the
    per-instant variant needs), robot 0 exactly the paper's, the others with their own
    initial pose and fault (k_R, k_L, onset) drawn as in ``varied_robots``."""
    p = varied_robots(n, seed)
    p[:, 6:] = paper_robots(1)[0, 6:]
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
# Elementary functions from multiplies, adds, one rounding and bit operations, so that
# XLA:CPU vectorises them (4 float64 lanes under AVX2) inside the fusion; its own
# float64 sin/cos/exp/tanh are per-element calls (measured below, `elementwise_ns`).
# ---------------------------------------------------------------------------------
_PI = Fraction("3.14159265358979323846264338327950288419716939937510582097494459")
_LN2 = Fraction("0.693147180559945309417232121458176568075500134360255254120680009")
_MAGIC = 6755399441055744.0  # 1.5·2^52: x + _MAGIC has the integer x in its low bits


def _head(x: Fraction, bits: int) -> float:
    """x rounded down to `bits` significant bits (a Cody-Waite part: k·part is exact)."""
    m, e = math.frexp(float(x))
    return math.ldexp(math.floor(math.ldexp(m, bits)), e - bits)


_PIO2_1 = _head(_PI / 2, 33)
_PIO2_2 = _head(_PI / 2 - Fraction(_PIO2_1), 33)
_PIO2_3 = float(_PI / 2 - Fraction(_PIO2_1) - Fraction(_PIO2_2))
_LN2_HI = _head(_LN2, 32)
_LN2_LO = float(_LN2 - Fraction(_LN2_HI))
# Taylor coefficients: sin r = r + r z Σ S_k z^k, cos r = 1 + z Σ C_k z^k (z = r², |r| ≤ π/4,
# truncation below 1e-16 relative); exp r = Σ r^k/k! to degree 13 (|r| ≤ ln2/2)
_SIN = [(-1) ** k / math.factorial(2 * k + 1) for k in range(1, 9)]
_COS = [(-1) ** k / math.factorial(2 * k) for k in range(1, 10)]
_EXP = [1.0 / math.factorial(k) for k in range(14)]


def _poly(z, cs):
    acc = cs[-1]
    for c in reversed(cs[:-1]):
        acc = acc * z + c
    return acc


def sincos_reduced(r):
    """(sin r, cos r) for |r| ≤ π/4 (no reduction): the kernels of ``sincos``."""
    z = r * r
    return r + (r * z) * _poly(z, _SIN), 1.0 + z * _poly(z, _COS)


def sincos(x):
    """(sin x, cos x), float64, within ~1 ulp for |x| ≤ 1e5: Cody-Waite reduction by a
    three-part π/2, the quadrant from the rounded multiple's low bits."""
    k = jnp.round(x * float(2 / _PI))
    q = lax.bitcast_convert_type(k + _MAGIC, jnp.int64)
    r = ((x - k * _PIO2_1) - k * _PIO2_2) - k * _PIO2_3
    s, c = sincos_reduced(r)
    swap = (q & 1) != 0
    s, c = jnp.where(swap, c, s), jnp.where(swap, s, c)
    s_sign = (q & 2) << 62  # quadrants 2, 3: −sin
    c_sign = ((q + 1) & 2) << 62  # quadrants 1, 2: −cos
    s = lax.bitcast_convert_type(lax.bitcast_convert_type(s, jnp.int64) ^ s_sign, jnp.float64)
    c = lax.bitcast_convert_type(lax.bitcast_convert_type(c, jnp.int64) ^ c_sign, jnp.float64)
    return s, c


def exp(x):
    """e^x, float64, |x| ≤ 700 (clamped), within 1 ulp: x = k ln2 + r, 2^k from the bits."""
    x = jnp.clip(x, -700.0, 700.0)
    k = jnp.round(x * float(1 / _LN2))
    r = (x - k * _LN2_HI) - k * _LN2_LO
    ki = lax.bitcast_convert_type(k + _MAGIC, jnp.int64) - lax.bitcast_convert_type(jnp.float64(_MAGIC), jnp.int64)
    return _poly(r, _EXP) * lax.bitcast_convert_type((ki + 1023) << 52, jnp.float64)


def tanh_exp(x):
    """tanh x = 1 − 2/(e^{2x} + 1) through one ``exp`` (absolute error < 4e-16)."""
    return 1.0 - 2.0 / (exp(jnp.clip(2.0 * x, -40.0, 40.0)) + 1.0)


def tanh_jexp(x):
    """tanh x through one ``jnp.exp``."""
    return 1.0 - 2.0 / (jnp.exp(jnp.clip(2.0 * x, -40.0, 40.0)) + 1.0)


def sincos_jnp(x):
    return jnp.sin(x), jnp.cos(x)


# ---------------------------------------------------------------------------------
# The loop's formulations (the module docstring says what each measured)
# ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class Formulation:
    """How the batched step is written; every choice computes the same loop."""

    exo: Literal["per-instant", "per-robot"] = "per-instant"
    """per-instant: reference and disturbance once per RK4 node time, shared by all robots
    (a table computed per call, scanned over); per-robot: every robot its own parameters"""
    trig: Literal["jnp", "poly", "add", "addc"] = "add"
    """sin θ, cos θ of the RK4 stages: jnp: jnp.sin/cos per stage; poly: ``sincos`` per
    stage; add: ``sincos`` of θ at each step start, the stages by angle addition
    (θ + δ, δ = h/2·k_θ: ``sincos_reduced(δ)``); addc: as add, and the next step's start
    by angle addition too (``sincos`` once per 10-step scan iteration)"""
    tanh: Literal["jnp", "exp", "jexp"] = "exp"
    """tanh(s/ε): jnp.tanh, or 1 − 2/(e^{2x}+1) through ``exp`` (exp) or jnp.exp (jexp)"""
    exo_trig: Literal["jnp", "poly", "rot"] = "rot"
    """per-robot: sin/cos of the reference and disturbance phases at each node: jnp,
    ``sincos`` (poly), or ``sincos`` once per scan iteration and rotations by the robot's
    precomputed (cos, sin)(ω h/2) for the nodes in between (rot)"""
    unroll: int = 1
    """``lax.scan(..., unroll=)`` of the ten physics steps of an iteration (measured at
    N = 1024 on one core: 1 is 2× faster than 2, whose fusions XLA splits; 5 and 10 take
    more than ten minutes to compile)"""


BEST = {
    "per-instant": Formulation(exo="per-instant"),
    "per-robot": Formulation(exo="per-robot"),
}


class Exo(NamedTuple):
    """Exogenous signals at one time (§3, §7), what ``rhs`` reads: the reference point,
    its heading (cos, sin), speed and turn rate and their derivatives, vr·cos θ_r, vr·sin θ_r,
    the disturbance torques."""

    xr: Any
    yr: Any
    cr: Any
    sr: Any
    vr: Any
    wr: Any
    vr_dot: Any
    wr_dot: Any
    vrcr: Any
    vrsr: Any
    d1: Any
    d2: Any


def exo_from_phases(p, t, s, c, s1, s2) -> Exo:
    """The unicycle feed-forward of x_r = speed·t, y_r = A (sin(ωt + φ) − sin φ) (§3) from
    s, c = sin, cos(ωt + φ), and Δ_i = a_i s_i (§7). `p`: a dict of the scenario values
    (scalars or (N,) arrays) with "sin_phase" = sin φ."""
    a, om, speed = p["ref_amplitude"], p["ref_omega"], p["ref_speed"]
    # path derivatives: ṗ = (speed, A ω cos), p̈ = (0, −A ω² sin), p⃛ = (0, −A ω³ cos)
    d1y = (a * om) * c
    d2y = (-a * om * om) * s
    d3y = (-a * om * om * om) * c
    v2 = speed * speed + d1y * d1y
    iv = 1.0 / jnp.sqrt(v2)
    iv2 = iv * iv
    return Exo(
        xr=speed * t,
        yr=a * (s - p["sin_phase"]),
        cr=speed * iv,
        sr=d1y * iv,
        vr=v2 * iv,
        wr=speed * d2y * iv2,
        vr_dot=d1y * d2y * iv,
        wr_dot=speed * iv2 * (d3y - 2.0 * d1y * d2y * d2y * iv2),
        vrcr=speed,
        vrsr=d1y,
        d1=p["dist_a1"] * s1,
        d2=p["dist_a2"] * s2,
    )


def exo_exact(p, t, sc) -> Exo:
    """``exo_from_phases`` with the phases' sin/cos from `sc` at time t."""
    s, c = sc(p["ref_omega"] * t + p["ref_phase"])
    s1 = sc(p["dist_w1"] * t + p["dist_p1"])[0]
    s2 = sc(p["dist_w2"] * t + p["dist_p2"])[0]
    return exo_from_phases(p, t, s, c, s1, s2)


def rhs(y, s, c, ex: Exo, kk, tanh):
    """dy/dt of the closed loop (§4-7) for all robots: y the 9 state components (each (N,)),
    (s, c) = (sin, cos) of y's θ, kk = (k_s, k_d, k_d2) of the held fault (eq. 11-12 as
    v_k = k_s v + k_d w, w_k = k_d2 v + k_s w; (1, 0, 0) when healthy)."""
    x, yy, _th, v, w, iev, iew, gam, alp = y
    ks, kd, kd2 = kk
    vk = ks * v + kd * w
    wk = kd2 * v + ks * w
    xd, yd = vk * c, vk * s
    # eq. 45: tracking error in the robot frame, θ_e through angle differences
    dx, dy = ex.xr - x, ex.yr - yy
    xe = c * dx + s * dy
    ye = c * dy - s * dx
    sin_the = ex.sr * c - ex.cr * s
    cos_the = ex.cr * c + ex.sr * s
    # eq. 46 and its exact time derivative along the loop (§5)
    q = KY * ye + KTH * sin_the
    vc = ex.vr * cos_the + KX * xe
    wc = ex.wr + ex.vr * q
    dxd = ex.vrcr - xd
    dyd = ex.vrsr - yd
    xe_dot = wk * ye + c * dxd + s * dyd
    ye_dot = c * dyd - s * dxd - wk * xe
    the_dot = ex.wr - wk
    vc_dot = ex.vr_dot * cos_the - ex.vr * sin_the * the_dot + KX * xe_dot
    wc_dot = ex.wr_dot + ex.vr_dot * q + ex.vr * (KY * ye_dot + KTH * cos_the * the_dot)
    # eq. 64-69: velocity errors, PI sliding surfaces, φ
    ev, ew = vc - v, wc - w
    s1, s2 = ev + BETA * iev, ew + BETA * iew
    phi1, phi2 = vc_dot + BETA * ev, wc_dot + BETA * ew
    # eq. 73-74: adaptive law, Lyapunov sign, Proj() stops outward motion at the bounds
    r1, r2 = A_RATE * s1 * phi1, B_RATE * s2 * phi2
    dgam = jnp.where(((gam >= GAMMA_HI) & (r1 > 0.0)) | ((gam <= GAMMA_LO) & (r1 < 0.0)), 0.0, r1)
    dalp = jnp.where(((alp >= ALPHA_HI) & (r2 > 0.0)) | ((alp <= ALPHA_LO) & (r2 < 0.0)), 0.0, r2)
    # eq. 76 with the clamped estimates, the disturbance on (u1, u2), eq. 44 with L/R on u2
    g = jnp.clip(gam, GAMMA_LO, GAMMA_HI)
    al = jnp.clip(alp, ALPHA_LO, ALPHA_HI)
    u1 = g * (phi1 + K1 * s1 + ETA1 * tanh(s1 * INV_EPS)) + ex.d1
    u2 = al * (phi2 + K2 * s2 + ETA2 * tanh(s2 * INV_EPS)) + ex.d2
    v_dot = u1 * V_U + V_WW * (w * w)
    w_dot = u2 * W_U - W_WV * (w * v)
    return (xd, yd, wk, v_dot, w_dot, ev, ew, dgam, dalp)


def _axpy(y, a, k):
    return tuple(yi + a * ki for yi, ki in zip(y, k))


def _rotate(sc, cs):
    """(sin, cos)(a + δ) from (sin, cos)(a) and (sin, cos)(δ)."""
    (s, c), (sd, cd) = sc, cs
    return s * cd + c * sd, c * cd - s * sd


def make_rollout(iterations: int, form: Formulation, donate: bool = True):
    """A jitted fn(carry, P, n0) -> carry advancing every robot by 10·`iterations` physics
    steps from step index n0 (a multiple of 10): ``lax.scan`` over 10-step iterations,
    each the 10 RK4 steps unrolled and one Table 3 sample at its end. carry = (state
    tuple of 9 (N,) arrays, (Σ e_x², Σ e_y²)); P = ``prepare(robots, form)``."""
    sc_stage = sincos_jnp if form.trig == "jnp" else sincos
    tanh = {"jnp": jnp.tanh, "exp": tanh_exp, "jexp": tanh_jexp}[form.tanh]
    exo_sc = sincos_jnp if form.exo_trig == "jnp" else sincos
    per_instant = form.exo == "per-instant"

    def one_step(y, sc0, n, ex0, exh, ex1, P):
        """One RK4 step from step n (t = n·dt): the new state, (sin, cos) of its θ."""
        t0 = n * DT
        on = t0 >= P["onset"]  # the fault flag, held over the step
        kk = (jnp.where(on, P["ks"], 1.0), jnp.where(on, P["kd"], 0.0), jnp.where(on, P["kd2"], 0.0))
        k1 = rhs(y, *sc0, ex0, kk, tanh)
        y2 = _axpy(y, H2, k1)
        sc2 = sc_stage(y2[2]) if form.trig in ("jnp", "poly") else _rotate(sc0, sincos_reduced(H2 * k1[2]))
        k2 = rhs(y2, *sc2, exh, kk, tanh)
        y3 = _axpy(y, H2, k2)
        sc3 = sc_stage(y3[2]) if form.trig in ("jnp", "poly") else _rotate(sc0, sincos_reduced(H2 * k2[2]))
        k3 = rhs(y3, *sc3, exh, kk, tanh)
        y4 = _axpy(y, DT, k3)
        sc4 = sc_stage(y4[2]) if form.trig in ("jnp", "poly") else _rotate(sc0, sincos_reduced(DT * k3[2]))
        k4 = rhs(y4, *sc4, ex1, kk, tanh)
        y1 = [yi + DT6 * ((a + d) + 2.0 * (b + c)) for yi, a, b, c, d in zip(y, k1, k2, k3, k4)]
        # §6: keep the estimates inside their projection bounds
        y1[7] = jnp.clip(y1[7], GAMMA_LO, GAMMA_HI)
        y1[8] = jnp.clip(y1[8], ALPHA_LO, ALPHA_HI)
        y1 = tuple(y1)
        if form.trig == "addc":
            sc1 = _rotate(sc0, sincos_reduced(y1[2] - y[2]))
        else:
            sc1 = None  # computed by the next step (or the next iteration)
        return y1, sc1

    def iteration(carry, xs, P):
        """Ten RK4 steps (an inner ``lax.scan``, unrolled `form.unroll` times) and one
        Table 3 sample at their end."""
        y, (sx, sy) = carry
        n0 = xs["n"]
        sc = sc_stage(y[2])
        js = jnp.arange(METRIC_EVERY, dtype=jnp.float64)
        if per_instant:
            t_at = xs["t"]  # each field (11,): both ends of the iteration's steps
            steps_xs = {
                "j": js,
                "e0": Exo(*(f[:-1] for f in t_at)),
                "e1": Exo(*(f[1:] for f in t_at)),
                "eh": Exo(*xs["h"]),
            }

            def body(c, x):
                y, sc = c
                y1, sc1 = one_step(y, sc, n0 + x["j"], x["e0"], x["eh"], x["e1"], P)
                return (y1, sc1 if sc1 is not None else sc_stage(y1[2])), None

            (y, _), _ = lax.scan(body, (y, sc), steps_xs, unroll=form.unroll)
            xr_end, yr_end = Exo(*t_at).xr[-1], Exo(*t_at).yr[-1]
        else:
            t0 = n0 * DT
            if form.exo_trig == "rot":
                # the phases' sin/cos exact at the iteration's start, rotated by ω h/2 to
                # each following node (re-anchored every 10 steps)
                ph = (
                    sincos(P["ref_omega"] * t0 + P["ref_phase"]),
                    sincos(P["dist_w1"] * t0 + P["dist_p1"]),
                    sincos(P["dist_w2"] * t0 + P["dist_p2"]),
                )
                rots = (P["rot_ref"], P["rot_d1"], P["rot_d2"])
                ex0 = exo_from_phases(P, t0, ph[0][0], ph[0][1], ph[1][0], ph[2][0])

                def body(c, j):
                    y, sc, ph, ex0 = c
                    ph = tuple(_rotate(a, r) for a, r in zip(ph, rots))
                    exh = exo_from_phases(P, (n0 + j) * DT + H2, ph[0][0], ph[0][1], ph[1][0], ph[2][0])
                    ph = tuple(_rotate(a, r) for a, r in zip(ph, rots))
                    ex1 = exo_from_phases(P, (n0 + j + 1.0) * DT, ph[0][0], ph[0][1], ph[1][0], ph[2][0])
                    y1, sc1 = one_step(y, sc, n0 + j, ex0, exh, ex1, P)
                    return (y1, sc1 if sc1 is not None else sc_stage(y1[2]), ph, ex1), None

                (y, _, _, ex_end), _ = lax.scan(body, (y, sc, ph, ex0), js, unroll=form.unroll)
            else:
                ex0 = exo_exact(P, t0, exo_sc)

                def body(c, j):
                    y, sc, ex0 = c
                    exh = exo_exact(P, (n0 + j) * DT + H2, exo_sc)
                    ex1 = exo_exact(P, (n0 + j + 1.0) * DT, exo_sc)
                    y1, sc1 = one_step(y, sc, n0 + j, ex0, exh, ex1, P)
                    return (y1, sc1 if sc1 is not None else sc_stage(y1[2]), ex1), None

                (y, _, ex_end), _ = lax.scan(body, (y, sc, ex0), js, unroll=form.unroll)
            xr_end, yr_end = ex_end.xr, ex_end.yr
        # Table 3: one sample per 10 ms, at the end of the iteration
        ex_, ey_ = xr_end - y[0], yr_end - y[1]
        return (y, (sx + ex_ * ex_, sy + ey_ * ey_)), None

    def rollout(carry, P, n0):
        ns = n0 + METRIC_EVERY * jnp.arange(iterations, dtype=jnp.float64)
        xs: dict = {"n": ns}
        if per_instant:
            # the shared signals at every node time of the call: t_n (steps + 1 of them) and
            # t_n + h/2, accurate jnp trigonometry, N-independent (computed once per call)
            steps = iterations * METRIC_EVERY
            n = n0 + jnp.arange(steps + 1, dtype=jnp.float64)
            t = n * DT
            th = t[:-1] + H2
            Q = {k: P[k][0] for k in SHARED + ("sin_phase",)}
            ta = [jnp.broadcast_to(f, t.shape) for f in exo_exact(Q, t, sincos_jnp)]
            tb = [jnp.broadcast_to(f, th.shape) for f in exo_exact(Q, th, sincos_jnp)]
            idx = METRIC_EVERY * jnp.arange(iterations)[:, None] + jnp.arange(METRIC_EVERY + 1)[None, :]
            xs["t"] = tuple(f[idx] for f in ta)  # (iterations, 11): both ends of each iteration
            xs["h"] = tuple(f.reshape(iterations, METRIC_EVERY) for f in tb)
        return lax.scan(lambda c, x: iteration(c, x, P), carry, xs)[0]

    return jax.jit(rollout, donate_argnums=(0,) if donate else ())


def prepare(robots, form: Formulation) -> dict:
    """The per-robot arrays the rollout reads: the scenario columns, the fault folded into
    (k_s, k_d, k_d2) (eq. 11-12), sin φ, and (per-robot, exo_trig rot) each phase's
    rotation by ω h/2 as (sin, cos)."""
    r = np.asarray(robots, np.float64)
    if form.exo == "per-instant" and not np.all(r[:, 6:] == r[:1, 6:]):
        raise ValueError("the per-instant variant needs every robot's reference and disturbance equal")
    col = {f: r[:, i] for i, f in enumerate(FIELDS)}
    kr, kl = col["k_R"], col["k_L"]
    P = dict(col)
    P["ks"] = 0.5 * (kr + kl)
    P["kd"] = 0.5 * L * (kr - kl)
    P["kd2"] = (kr - kl) / (2.0 * L)
    P["sin_phase"] = np.sin(col["ref_phase"])
    for name, om in (("rot_ref", col["ref_omega"]), ("rot_d1", col["dist_w1"]), ("rot_d2", col["dist_w2"])):
        P[name] = (np.sin(om * H2), np.cos(om * H2))
    return jax.tree_util.tree_map(jnp.asarray, P)


def initial_carry(robots):
    """The batch's carry at t = 0: state at the initial pose, at rest, γ̂(0) = m0 R,
    α̂(0) = I0 R / L; the first Table 3 sample (t = 0, x_r = 0, y_r = 0)."""
    r = np.asarray(robots, np.float64)
    n = r.shape[0]
    z = np.zeros(n)
    y = (r[:, 0], r[:, 1], r[:, 2], z, z, z, z, np.full(n, GAMMA0), np.full(n, ALPHA0))
    y = tuple(jnp.asarray(a.copy()) for a in y)
    return (y, (jnp.asarray(r[:, 0] ** 2), jnp.asarray(r[:, 1] ** 2)))


def run_episode(robots, form: Formulation, steps: int = EPISODE_STEPS) -> dict:
    """All robots for `steps` physics steps from t = 0: final states (N, 9) and RMSEs."""
    if steps % METRIC_EVERY:
        raise ValueError(f"steps must be a multiple of {METRIC_EVERY}")
    fn = make_rollout(steps // METRIC_EVERY, form)
    y, (sx, sy) = jax.device_get(fn(initial_carry(robots), prepare(robots, form), 0.0))
    n_samples = 1 + steps // METRIC_EVERY
    return {"state": np.stack(y, axis=1), "rmse_x": np.sqrt(sx / n_samples), "rmse_y": np.sqrt(sy / n_samples)}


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


def agreement(form: Formulation, n_robots: int = 8, seconds: float = 20.0, seed: int = 0) -> dict:
    """JAX (one batch: the paper robot and n_robots − 1 others: ``varied_robots`` for the
    per-robot variant, ``paper_fault_robots`` for the per-instant one) against one Rust Sim
    per robot (robot 0 against the preset "paper" itself): the largest absolute and
    relative RMSE differences and the largest absolute final-state difference (pose [m,
    rad], velocities, integrals, estimates)."""
    robots = paper_fault_robots(n_robots, seed) if form.exo == "per-instant" else varied_robots(n_robots, seed)
    steps = int(round(seconds / DT))
    jx = run_episode(robots, form, steps)
    worst_abs, worst_rel, worst_state, per_robot = 0.0, 0.0, 0.0, []
    for i, row in enumerate(robots):
        rs = rust_episode("paper" if i == 0 else rust_scenario_json(row), seconds)
        if abs(rs["time"] - seconds) > 1e-9:
            raise RuntimeError(f"robot {i}: the Rust episode ended at {rs['time']} s (diverged?)")
        dabs = max(abs(jx[k][i] - rs[k]) for k in ("rmse_x", "rmse_y"))
        rel = max(abs(jx[k][i] - rs[k]) / abs(rs[k]) for k in ("rmse_x", "rmse_y"))
        dstate = float(np.max(np.abs(jx["state"][i] - rs["state"])))
        worst_abs, worst_rel, worst_state = max(worst_abs, dabs), max(worst_rel, rel), max(worst_state, dstate)
        per_robot.append(
            {
                "robot": i,
                "rmse_x": (float(jx["rmse_x"][i]), rs["rmse_x"]),
                "rmse_y": (float(jx["rmse_y"][i]), rs["rmse_y"]),
                "rmse_abs_diff": dabs,
                "rmse_rel_diff": rel,
                "state_max_abs_diff": dstate,
            }
        )
    return {
        "variant": form.exo,
        "robots": n_robots,
        "seconds": seconds,
        "rmse_abs": worst_abs,
        "rmse_rel": worst_rel,
        "state_abs": worst_state,
        "per_robot": per_robot,
    }


# ---------------------------------------------------------------------------------
# Timing
# ---------------------------------------------------------------------------------
def timing_robots(n: int, form: Formulation, seed: int = 0) -> np.ndarray:
    """What a timed batch simulates: the paper scenario for every robot (bench_env.py's
    native rows), each with its own initial pose and fault; per-robot: its own reference
    and disturbance parameters too (``varied_robots``)."""
    return paper_fault_robots(n, seed) if form.exo == "per-instant" else varied_robots(n, seed)


class Timer:
    """One batch size and formulation: a compiled rollout of `steps` physics steps, chained
    call after call (the state continues, its buffers donated; back to t = 0 after a 20 s
    episode), compile excluded."""

    def __init__(self, n: int, steps: int, form: Formulation, seed: int = 0):
        self.n, self.steps, self.form = n, steps, form
        values = timing_robots(n, form, seed)
        self.values = values
        self.P = prepare(values, form)
        self.fn = make_rollout(steps // METRIC_EVERY, form)
        self.carry, self.n0 = initial_carry(values), 0
        t = time.perf_counter()
        self.call()  # compile + first run
        self.compile_s = time.perf_counter() - t

    def call(self):
        if self.n0 + self.steps > EPISODE_STEPS:
            self.carry, self.n0 = initial_carry(self.values), 0
        self.carry = self.fn(self.carry, self.P, float(self.n0))
        jax.block_until_ready(self.carry)
        self.n0 += self.steps

    def block(self, calls: int) -> Tuple[float, float]:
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
    """Physics steps per call (a multiple of 10 dividing 20 000): long enough that the
    per-call dispatch is amortised, short enough that a call at N = 4096 stays well under
    a second."""
    for s in (2000, 1000, 500, 250, 200, 100):
        if s * n <= 2_000_000 or s == 100:
            return s
    return 100


def elementwise_ns(fn, n: int = 1024, steps: int = 1000) -> float:
    """ns per element of one elementwise function (``lax.scan`` of `fn` over an (n,)
    float64 array), compile excluded, minus nothing: what the loop's building blocks cost."""
    f = jax.jit(lambda y: lax.scan(lambda c, _: (fn(c), None), y, None, length=steps)[0])
    y = f(jnp.linspace(0.1, 1.0, n)).block_until_ready()
    best = []
    for _ in range(5):
        t = time.perf_counter()
        y = f(y).block_until_ready()
        best.append(time.perf_counter() - t)
    return sorted(best)[2] * 1e9 / (steps * n)


def primitives_ns() -> dict:
    """ns per element of XLA's float64 sin, cos, exp, tanh and of this module's ``sincos``,
    ``exp``, ``tanh_exp`` (one (1024,) array, scan of 1000 steps, median of 5)."""
    return {
        "jnp.sin": elementwise_ns(lambda y: jnp.sin(y) + 0.5),
        "jnp.cos": elementwise_ns(lambda y: jnp.cos(y) + 0.5),
        "jnp.exp": elementwise_ns(lambda y: jnp.exp(-y) + 0.5),
        "jnp.tanh": elementwise_ns(lambda y: jnp.tanh(y) + 0.5),
        "sincos": elementwise_ns(lambda y: sum(sincos(y)) * 0.5),
        "exp": elementwise_ns(lambda y: exp(-y) + 0.5),
        "tanh_exp": elementwise_ns(lambda y: tanh_exp(y) + 0.5),
        "add (scan overhead)": elementwise_ns(lambda y: y * 0.999 + 0.5),
    }


# ---------------------------------------------------------------------------------
# Command line
# ---------------------------------------------------------------------------------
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
    variant: List[str] = field(default_factory=lambda: list(EXO_VARIANTS))
    """the variants to check or time: per-instant, per-robot"""
    trig: Optional[str] = None
    """override the variants' Formulation.trig (jnp, poly, add, addc) to measure its effect"""
    tanh: Optional[str] = None
    """override Formulation.tanh (jnp, exp, jexp)"""
    exo_trig: Optional[str] = None
    """override Formulation.exo_trig (jnp, poly, rot)"""
    unroll: Optional[int] = None
    """override Formulation.unroll"""
    primitives: bool = False
    """print ns per element of XLA's sin/cos/exp/tanh and of this module's replacements"""
    worker: bool = False
    """bench_env.py's timing subprocess (JSON lines on stdout, commands on stdin)"""
    sizes: List[int] = field(default_factory=lambda: list(SIZES))
    """--worker: batch sizes to compile (each for every --variant)"""
    seed: int = 0
    """seeds the varied robots (--check) and the timed batches' scenario values"""


def parse_args(argv: Optional[Sequence[str]] = None) -> Args:
    """``Args`` from the command line (tyro: every field is a ``--flag``, its docstring the help)."""
    args = tyro.cli(Args, args=argv, description=__doc__.split("\n\n")[0])
    bad = [v for v in args.variant if v not in EXO_VARIANTS]
    if bad:
        raise SystemExit(f"--variant: unknown {bad}; choose from {list(EXO_VARIANTS)}")
    return args


def formulations(args: Args) -> dict:
    """variant -> Formulation: ``BEST`` with the command line's overrides."""
    over = {k: getattr(args, k) for k in ("trig", "tanh", "exo_trig", "unroll") if getattr(args, k) is not None}
    allowed = {
        "trig": ("jnp", "poly", "add", "addc"),
        "tanh": ("jnp", "exp", "jexp"),
        "exo_trig": ("jnp", "poly", "rot"),
    }
    for k, v in over.items():
        if k in allowed and v not in allowed[k]:
            raise SystemExit(f"--{k.replace('_', '-')}: {v!r} is not one of {allowed[k]}")
    return {v: replace(BEST[v], **over) for v in args.variant}


def worker(forms: dict, sizes, seed: int) -> None:
    """bench_env.py's subprocess: compile one Timer per (variant, N), print a ready line,
    then answer requests "variant N calls" (one per stdin line; calls = 0 calibrates:
    seconds per call) with a JSON line {ns, cpu_per_wall}. Compiled executables are kept in
    JAX's persistent cache under target/ (a rerun skips most of the compile; the timed
    blocks never include it)."""
    cache = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "target", "jax-cache")
    jax.config.update("jax_compilation_cache_dir", os.path.normpath(cache))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
    timers = {(v, n): Timer(n, steps_for(n), f, seed) for v, f in forms.items() for n in sizes}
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
        "variants": {v: str(f) for v, f in forms.items()},
        "compile_s": {f"{v} {n}": t.compile_s for (v, n), t in timers.items()},
        "steps": {f"{v} {n}": t.steps for (v, n), t in timers.items()},
        "sin_ns": elementwise_ns(lambda y: jnp.sin(y) + 0.5),
        "tanh_ns": elementwise_ns(lambda y: jnp.tanh(y) + 0.5),
        "sincos_ns": elementwise_ns(lambda y: sum(sincos(y)) * 0.5),
    }
    print(json.dumps(ready), flush=True)
    for line in sys.stdin:
        parts = line.split()
        if not parts:
            continue
        if parts[0] == "quit":
            break
        v, n, calls = parts[0], int(parts[1]), int(parts[2])
        t = timers[(v, n)]
        if calls == 0:
            t0 = time.perf_counter()
            t.call()
            print(json.dumps({"n": n, "s_per_call": time.perf_counter() - t0}), flush=True)
            continue
        ns, cpu = t.block(calls)
        print(json.dumps({"n": n, "ns": ns, "cpu_per_wall": cpu}), flush=True)


def main(argv: Optional[Sequence[str]] = None) -> int:
    args = parse_args(argv)
    forms = formulations(args)
    if args.worker:
        worker(forms, args.sizes, args.seed)
        return 0
    if args.primitives:
        for k, v in primitives_ns().items():
            print(f"{k:>20s}: {v:6.2f} ns per element")
        return 0
    if args.check:
        for v, form in forms.items():
            a = agreement(form, args.robots, args.seconds, args.seed)
            print(f"{v} ({form}):")
            for r in a["per_robot"]:
                print(
                    f"  robot {r['robot']}: rmse_x JAX {r['rmse_x'][0]:.15e} Rust {r['rmse_x'][1]:.15e}; "
                    f"rmse_y JAX {r['rmse_y'][0]:.15e} Rust {r['rmse_y'][1]:.15e}; "
                    f"final state max |diff| {r['state_max_abs_diff']:.2e}"
                )
            print(
                f"  {a['robots']} robots, {a['seconds']:g} s: max RMSE difference {a['rmse_abs']:.2e} m "
                f"(relative {a['rmse_rel']:.2e}), max absolute final-state difference {a['state_abs']:.2e}"
            )
        return 0
    for v, form in forms.items():
        for n in args.time or SIZES:
            t = Timer(n, steps_for(n), form, args.seed)
            probe = time.perf_counter()
            t.call()
            calls = max(1, int(round(0.5 / (time.perf_counter() - probe))))
            ns = sorted(t.block(calls)[0] for _ in range(3))
            print(
                f"{v:>11s} N = {n:5d}: {ns[1]:.1f} ns per physics step per robot "
                f"(median of 3; compile {t.compile_s:.1f} s)"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
