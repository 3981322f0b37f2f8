"""Pure-Python/NumPy reference implementation of the ddmr closed loop (paper scenario).

This is the baseline that a Python researcher would write straight from
``docs/model.md`` (equation numbers in the comments are the paper's), used to compare
against the Rust core (crate ``ddmr``).  It is meant to be faithful and reasonably
efficient, not artificially slow: it follows the same conventions as the Rust core so
that the two can be compared number for number.

Paper scenario (docs/model.md §3, §4, §7):
  * reference x_r = t, y_r = sin t, consistent reading (θ_r, v_r, w_r, v̇_r, ẇ_r from
    the path, §3);
  * 50 % kinematic loss of effectiveness on both wheels from t = 6 s (eq. 11-12, §4);
  * disturbances Δ1 = 0.25 sin 3t, Δ2 = 0.75 cos 2t on (u1, u2) (§7);
  * no torque limit, no sensor noise, robot at rest at the origin;
  * L/R on u2 in the angular dynamics (§7), Lyapunov sign of the adaptive law (§6).

Conventions shared with the Rust core (src/sim.rs ``Loop::rhs``/``Sim::physics_step``):
  * state of 11: x, y, θ, v, w, ∫e_v, ∫e_w, γ̂, α̂, PID filter 1, PID filter 2;
    γ̂(0) = m0 R, α̂(0) = I0 R / L (Table 1 values);
  * classical RK4 with a fixed step (1 ms); time of step n is t_n = n·dt; the gains K
    and the fault flag are held over a step; the fault is active for steps that start
    at t_n >= 6 s; reference and disturbance are evaluated at the stage times
    t_n, t_n + dt/2, t_{n+1};
  * γ̂, α̂ are clamped into [17.51, 37.51]·R and [0.57, 4.57]·R/L after every step
    and inside the control law; Proj() stops the adaptation at the bounds (eq. 74);
  * Table-3 RMSE of x_r − x and y_r − y over samples every 10 ms, including t = 0;
  * the episode stops early ("diverged") if the position error exceeds 5 m.

Numerics: the per-evaluation arithmetic is scalar and uses Python floats with the
``math`` module, and the 11-vector RK4 combinations are list comprehensions.  That
is deliberate: for scalars and an 11-element vector, NumPy's per-call overhead
(~1 µs per ufunc call, and slow ``np.float64`` scalar arithmetic after indexing)
makes a vectorised right-hand side several times *slower* than plain floats, so the
fastest straightforward pure-Python form is the fair baseline.  NumPy is used where
it is natural, for the NN tuner's small matrix algebra (§8), which runs only every
10 ms.  (``--numpy-state`` times an otherwise identical variant whose RK4 state is a
NumPy array, for reference.)

The NN tuner draws its initial weights from the same ChaCha8 stream as the Rust core
(rand_chacha 0.9 ``ChaCha8Rng::seed_from_u64(seed)``, stream 1, U[lo, hi) from the top
53 bits of each u64), re-implemented below in pure Python, so ``gain_source="nn_tuner"``
is comparable too.

Usage:
    python3 benchmarks/pure_python_loop.py            # one 20 s ASMC episode
    python3 benchmarks/pure_python_loop.py --all      # every controller, T = 15, 20
"""

import math
import sys
import time
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np
import tyro

# ---------------------------------------------------------------------------------
# docs/model.md §1: robot parameters (Table 1) and derived quantities (eq. 26, 27, 44)
# ---------------------------------------------------------------------------------
MC, MW, R, L, D = 17.0, 0.5, 0.095, 0.24, 0.05
IC, IM, IW = 0.537, 0.0011, 0.0023
M = MC + 2.0 * MW  # eq. 26
I = IC + MC * D * D + 2.0 * MW * L * L + 2.0 * IM  # eq. 27
M0 = M + 2.0 * IW / (R * R)  # eq. 44
I0 = I + 2.0 * L * L * IW / (R * R)  # eq. 44
MCD = MC * D  # coupling coefficient m_c d
U2_GAIN = L / R  # §7: L/R on u2 (not printed 1/R)

# docs/model.md §5: nominal kinematic gains K0 = (Kx, Ky, Kθ)
K0 = (2.0, 150.0, 5.0)

# docs/model.md §4: kinematic loss of effectiveness
T_FAULT, K_R_FAULT, K_L_FAULT = 6.0, 0.5, 0.5

# docs/model.md §7: disturbances Δ1 = 0.25 sin 3t, Δ2 = 0.75 cos 2t
DIST_A1, DIST_W1, DIST_A2, DIST_W2 = 0.25, 3.0, 0.75, 2.0

# docs/model.md §6: ASMC / SMC constants
BETA, K1, K2, EPS, A_RATE, B_RATE, ETA1, ETA2 = 5.0, 0.171, 0.171, 0.05, 0.5, 0.5, 4.0, 4.0
GAMMA_LO, GAMMA_HI = 17.51 * R, 37.51 * R  # γ ∈ [17.51, 37.51]·R
ALPHA_LO, ALPHA_HI = 0.57 * R / L, 4.57 * R / L  # α ∈ [0.57, 4.57]·R/L
GAMMA0 = M0 * R  # γ̂(0) = m0 R
ALPHA0 = I0 * R / L  # α̂(0) = I0 R / L

# docs/model.md §6: PID (eq. 77, Table 2): (Kp, Ki, Kd, N) per channel
PID1 = (77.18, 35.64, -0.01, 54.8)  # e_v -> u1
PID2 = (5.32, 21.86, -0.06, 77.51)  # e_w -> u2

# docs/model.md §8: NN tuner constants
NN_TS = 0.01
NN_HIDDEN = 10
NN_IN_SCALE = (0.5, 0.2)
NN_LO = np.array([-5.0, -3.0, -math.pi])
NN_HI = np.array([25.0, 3.0, math.pi])
NN_CLIP = 0.01
NN_INIT = 0.5
NN_ZETA, NN_MOMENTUM = 0.1, 0.5
NN_JAC_CLIP, NN_MIN_DU = 10.0, 1e-4
NN_G = (1.0, 1.0, 1.0)
NN_GAIN_RATE, NN_GAIN_MIN, NN_GAIN_MAX = 3e-4, 0.1, 10.0

# docs/model.md §9 / Table 3: metrics
METRIC_PERIOD = 0.01
DIVERGENCE_BOUND = 5.0

TWO_PI = 2.0 * math.pi
PI = math.pi


# ---------------------------------------------------------------------------------
# Exogenous signals
# ---------------------------------------------------------------------------------
def reference(t):
    """docs/model.md §3, consistent reading of x_r = t, y_r = sin t.

    Returns (x_r, y_r, θ_r, v_r, w_r, v̇_r, ẇ_r, ẋ_r, ẏ_r).
    """
    s = math.sin(t)
    c = math.cos(t)
    q = 1.0 + c * c
    v_r = math.sqrt(q)
    return (
        t,  # x_r
        s,  # y_r
        math.atan2(c, 1.0),  # θ_r = atan2(cos t, 1)
        v_r,  # v_r = √(1 + cos² t)
        -s / q,  # w_r = −sin t / (1 + cos² t)
        -s * c / v_r,  # v̇_r = −sin t cos t / v_r
        -c * (3.0 - c * c) / (q * q),  # ẇ_r = −cos t (3 − cos² t) / (1 + cos² t)²
        1.0,  # ẋ_r
        c,  # ẏ_r
    )


def disturbance(t):
    """docs/model.md §7: (Δ1, Δ2) = (0.25 sin 3t, 0.75 cos 2t)."""
    return (DIST_A1 * math.sin(DIST_W1 * t), DIST_A2 * math.cos(DIST_W2 * t))


def wrap_angle(a):
    """Wrap into (−π, π] (docs/model.md §5)."""
    r = a % TWO_PI
    if r > PI:
        r -= TWO_PI
    return r


def tracking_error(x, y, th, ref):
    """Eq. 45: (x_e, y_e, θ_e) in the robot frame, plus sin/cos of θ and θ_e."""
    s = math.sin(th)
    c = math.cos(th)
    dx = ref[0] - x
    dy = ref[1] - y
    the = wrap_angle(ref[2] - th)
    return (c * dx + s * dy, -s * dx + c * dy, the, math.sin(the), math.cos(the), s, c)


# ---------------------------------------------------------------------------------
# The closed loop's right-hand side (docs/model.md §4-7)
# ---------------------------------------------------------------------------------
def closed_loop_rhs(y, ref, dist, gains, kin, controller):
    """dy/dt of the 11-state closed loop for one RK4 stage.

    y: state list; ref: reference(t); dist: disturbance(t); gains: (Kx, Ky, Kθ);
    kin: kinematic wheel effectiveness (k_R, k_L) held over the step;
    controller: "asmc" | "smc" | "pid".
    """
    x, yy, th, v, w, iev, iew, gam, alp, xf1, xf2 = y
    kx, ky, kth = gains

    # Eq. 11-12 (docs/model.md §4): faulty kinematics, wheel speeds scaled in the
    # kinematic model only.
    phi_r = (v + L * w) / R
    phi_l = (v - L * w) / R
    a = kin[0] * phi_r
    b = kin[1] * phi_l
    v_k = 0.5 * R * (a + b)
    w_k = 0.5 * R / L * (a - b)
    s = math.sin(th)
    c = math.cos(th)
    x_dot = v_k * c
    y_dot = v_k * s
    th_dot = w_k

    # Eq. 45: tracking error in the robot frame.
    x_r, y_r, th_r, v_r, w_r, v_r_dot, w_r_dot, x_r_dot, y_r_dot = ref
    dx = x_r - x
    dy = y_r - yy
    x_e = c * dx + s * dy
    y_e = -s * dx + c * dy
    th_e = wrap_angle(th_r - th)
    sin_the = math.sin(th_e)
    cos_the = math.cos(th_e)

    # Eq. 46: kinematic command.
    v_c = v_r * cos_the + kx * x_e
    w_c = w_r + v_r * (ky * y_e + kth * sin_the)

    # Eq. 64: velocity errors.
    e_v = v_c - v
    e_w = w_c - w

    d_gam = 0.0
    d_alp = 0.0
    d_xf1 = 0.0
    d_xf2 = 0.0
    if controller == "pid":
        # Eq. 77, Table 2: parallel PID with filtered derivative,
        # u = Kp e + Ki ∫e + Kd N (e − x_f), ẋ_f = N (e − x_f).
        kp, ki, kd, n = PID1
        d_xf1 = n * (e_v - xf1)
        u1 = kp * e_v + ki * iev + kd * d_xf1
        kp, ki, kd, n = PID2
        d_xf2 = n * (e_w - xf2)
        u2 = kp * e_w + ki * iew + kd * d_xf2
    else:
        # docs/model.md §5: exact analytic v̇_c, ẇ_c along the closed loop, K held.
        dxd = x_r_dot - x_dot
        dyd = y_r_dot - y_dot
        x_e_dot = th_dot * y_e + c * dxd + s * dyd
        y_e_dot = -th_dot * x_e - s * dxd + c * dyd
        th_e_dot = w_r - th_dot
        v_c_dot = v_r_dot * cos_the - v_r * sin_the * th_e_dot + kx * x_e_dot
        w_c_dot = w_r_dot + v_r_dot * (ky * y_e + kth * sin_the) + v_r * (ky * y_e_dot + kth * cos_the * th_e_dot)

        # Eq. 65, 69: PI sliding surfaces and φ.
        s1 = e_v + BETA * iev
        s2 = e_w + BETA * iew
        phi1 = v_c_dot + BETA * e_v
        phi2 = w_c_dot + BETA * e_w

        if controller == "asmc":
            # Eq. 73-74 with the Lyapunov sign (docs/model.md §6): γ̂̇ = Proj(+a s1 φ1).
            r1 = A_RATE * s1 * phi1
            r2 = B_RATE * s2 * phi2
            d_gam = 0.0 if (gam >= GAMMA_HI and r1 > 0.0) or (gam <= GAMMA_LO and r1 < 0.0) else r1
            d_alp = 0.0 if (alp >= ALPHA_HI and r2 > 0.0) or (alp <= ALPHA_LO and r2 < 0.0) else r2
            g = min(max(gam, GAMMA_LO), GAMMA_HI)
            al = min(max(alp, ALPHA_LO), ALPHA_HI)
        else:
            # SMC: the same law with γ̂, α̂ frozen at their initial values.
            g = GAMMA0
            al = ALPHA0
        # Eq. 76.
        u1 = g * (phi1 + K1 * s1 + ETA1 * math.tanh(s1 / EPS))
        u2 = al * (phi2 + K2 * s2 + ETA2 * math.tanh(s2 / EPS))

    # docs/model.md §7: additive disturbance on (u1, u2), then eq. 44 with L/R on u2.
    # (Wheel torques τ_R,L = (u1a ± u2a)/2, eq. 37; not needed without a torque
    # limit or torque fault.)
    u1a = u1 + dist[0]
    u2a = u2 + dist[1]
    v_dot = (u1a / R + MCD * w * w) / M0
    w_dot = (U2_GAIN * u2a - MCD * w * v) / I0

    return [x_dot, y_dot, th_dot, v_dot, w_dot, e_v, e_w, d_gam, d_alp, d_xf1, d_xf2]


def rk4_step(y, dt, ex0, exh, ex1, gains, kin, controller):
    """Classical RK4 (docs/model.md §9); ex* = (reference, disturbance) at t, t+dt/2, t+dt."""
    h2 = 0.5 * dt
    k1 = closed_loop_rhs(y, ex0[0], ex0[1], gains, kin, controller)
    k2 = closed_loop_rhs([yi + h2 * ki for yi, ki in zip(y, k1)], exh[0], exh[1], gains, kin, controller)
    k3 = closed_loop_rhs([yi + h2 * ki for yi, ki in zip(y, k2)], exh[0], exh[1], gains, kin, controller)
    k4 = closed_loop_rhs([yi + dt * ki for yi, ki in zip(y, k3)], ex1[0], ex1[1], gains, kin, controller)
    h6 = dt / 6.0
    return [yi + h6 * (a + 2.0 * b + 2.0 * c + d) for yi, a, b, c, d in zip(y, k1, k2, k3, k4)]


def rk4_step_numpy(y, dt, ex0, exh, ex1, gains, kin, controller):
    """The same RK4 step with the state as a NumPy array (the "vectorised" style)."""
    h2 = 0.5 * dt
    k1 = np.array(closed_loop_rhs(y, ex0[0], ex0[1], gains, kin, controller))
    k2 = np.array(closed_loop_rhs(y + h2 * k1, exh[0], exh[1], gains, kin, controller))
    k3 = np.array(closed_loop_rhs(y + h2 * k2, exh[0], exh[1], gains, kin, controller))
    k4 = np.array(closed_loop_rhs(y + dt * k3, ex1[0], ex1[1], gains, kin, controller))
    return y + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


# ---------------------------------------------------------------------------------
# The NN gain tuner (docs/model.md §8, eq. 47-63)
# ---------------------------------------------------------------------------------
_MASK32 = 0xFFFFFFFF
_MASK64 = 0xFFFFFFFFFFFFFFFF


def _rotl32(v, n):
    return ((v << n) | (v >> (32 - n))) & _MASK32


def _chacha_block(key, counter, nonce, double_rounds=4):
    """One ChaCha block (16 u32 words); ChaCha8 = 4 double rounds."""
    st = (
        [0x61707865, 0x3320646E, 0x79622D32, 0x6B206574]
        + list(key)
        + [counter & _MASK32, counter >> 32, nonce & _MASK32, nonce >> 32]
    )
    x = list(st)

    def qr(a, b, c, d):
        x[a] = (x[a] + x[b]) & _MASK32
        x[d] = _rotl32(x[d] ^ x[a], 16)
        x[c] = (x[c] + x[d]) & _MASK32
        x[b] = _rotl32(x[b] ^ x[c], 12)
        x[a] = (x[a] + x[b]) & _MASK32
        x[d] = _rotl32(x[d] ^ x[a], 8)
        x[c] = (x[c] + x[d]) & _MASK32
        x[b] = _rotl32(x[b] ^ x[c], 7)

    for _ in range(double_rounds):
        qr(0, 4, 8, 12)
        qr(1, 5, 9, 13)
        qr(2, 6, 10, 14)
        qr(3, 7, 11, 15)
        qr(0, 5, 10, 15)
        qr(1, 6, 11, 12)
        qr(2, 7, 8, 13)
        qr(3, 4, 9, 14)
    return [(a + b) & _MASK32 for a, b in zip(x, st)]


class ChaCha8Stream:
    """rand_chacha 0.9 ``ChaCha8Rng::seed_from_u64(seed)`` + ``set_stream(stream)``,
    as the Rust core's ``rng::stream`` builds it; ``next_u64`` as rand_core's BlockRng."""

    def __init__(self, seed, stream):
        # rand_core's seed_from_u64: PCG32 fills the 32-byte key, 4 bytes at a time.
        state = seed & _MASK64
        key = []
        for _ in range(8):
            state = (state * 6364136223846793005 + 11634580027462260723) & _MASK64
            xorshifted = (((state >> 18) ^ state) >> 27) & _MASK32
            rot = state >> 59
            key.append(((xorshifted >> rot) | (xorshifted << ((32 - rot) & 31))) & _MASK32)
        self.key = key
        self.nonce = stream & _MASK64
        self.counter = 0
        self.words = []

    def next_u32(self):
        if not self.words:
            self.words = _chacha_block(self.key, self.counter, self.nonce)
            self.counter += 1
        return self.words.pop(0)

    def next_u64(self):
        lo = self.next_u32()
        hi = self.next_u32()
        return (hi << 32) | lo

    def uniform(self, lo, hi):
        """U[lo, hi) from the top 53 bits of one u64 (src/rng.rs ``uniform``)."""
        u = (self.next_u64() >> 11) * (1.0 / (1 << 53))
        return lo + (hi - lo) * u


def _sigmoid(z):
    return 1.0 / (1.0 + np.exp(-z))


class NNTuner:
    """2-layer sigmoid network predicting the pose from (v_c, w_c) (eq. 55-56), trained
    online by back-propagation with momentum (eq. 58-61); its finite-difference
    Jacobian (eq. 62) drives the gain gradient step (eq. 53-54, 63)."""

    def __init__(self, seed=0):
        rng = ChaCha8Stream(seed, 1)  # the episode's NN stream (src/rng.rs STREAM_NN)

        def u():
            return rng.uniform(-NN_INIT, NN_INIT)

        # Draw order as the Rust core: V (row-major), v0, W (row-major), w0.
        self.V = np.array([[u(), u()] for _ in range(NN_HIDDEN)])
        self.v0 = np.array([u() for _ in range(NN_HIDDEN)])
        self.W = np.array([[u() for _ in range(NN_HIDDEN)] for _ in range(3)])
        self.w0 = np.array([u() for _ in range(3)])
        self.dV = np.zeros_like(self.V)
        self.dv0 = np.zeros_like(self.v0)
        self.dW = np.zeros_like(self.W)
        self.dw0 = np.zeros_like(self.w0)
        self.prev = None  # (ŷ_{k−1}, u_{k−1})
        self.jac = np.zeros((3, 2))  # eq. 62

    def update(self, gains, v_c, w_c, pose, err, v_r):
        """One sample (docs/model.md §8 steps 1-6); returns the gains for the next interval."""
        x_e, y_e, th_e, sin_the, _cos_the, s, c = err
        # 1. Input and target pose mapped from [lo, hi] to (0, 1), clipped.
        inp = np.array([NN_IN_SCALE[0] * v_c, NN_IN_SCALE[1] * w_c])
        pose_w = np.array([pose[0], pose[1], wrap_angle(pose[2])])
        target = np.clip((pose_w - NN_LO) / (NN_HI - NN_LO), NN_CLIP, 1.0 - NN_CLIP)
        # 2. Forward pass (eq. 55-56).
        h = _sigmoid(self.V @ inp + self.v0)
        o = _sigmoid(self.W @ h + self.w0)
        y_hat = NN_LO + (NN_HI - NN_LO) * o
        # 3. Back-propagation with momentum (eq. 58-61), biases included.
        delta_o = o * (1.0 - o) * (target - o)
        delta_h = h * (1.0 - h) * (self.W.T @ delta_o)
        self.dW = NN_ZETA * np.outer(delta_o, h) + NN_MOMENTUM * self.dW
        self.W += self.dW
        self.dw0 = NN_ZETA * delta_o + NN_MOMENTUM * self.dw0
        self.w0 += self.dw0
        self.dV = NN_ZETA * np.outer(delta_h, inp) + NN_MOMENTUM * self.dV
        self.V += self.dV
        self.dv0 = NN_ZETA * delta_h + NN_MOMENTUM * self.dv0
        self.v0 += self.dv0
        # 4. Finite-difference Jacobian (eq. 62), column by column.
        u_now = (v_c, w_c)
        if self.prev is not None:
            y_prev, u_prev = self.prev
            for j in range(2):
                du = u_now[j] - u_prev[j]
                if abs(du) >= NN_MIN_DU:
                    self.jac[:, j] = np.clip((y_hat - y_prev) / du, -NN_JAC_CLIP, NN_JAC_CLIP)
        self.prev = (y_hat, u_now)
        # 5. ∂J/∂K = −e_pᵀ g Rot(θ) Jac D (eq. 53-54), D = [[x_e,0,0],[0,v_r y_e,v_r sin θ_e]].
        eg = (x_e * NN_G[0], y_e * NN_G[1], th_e * NN_G[2])
        row = np.array([eg[0] * c - eg[1] * s, eg[0] * s + eg[1] * c, eg[2]])
        rj = row @ self.jac
        grad = np.array([-rj[0] * x_e, -rj[1] * v_r * y_e, -rj[1] * v_r * sin_the])
        # 6. Gain step (eq. 63) with clamping into [0.1 K0, 10 K0].
        k0 = np.array(K0)
        k = np.clip(np.array(gains) - NN_GAIN_RATE * k0 * grad, NN_GAIN_MIN * k0, NN_GAIN_MAX * k0)
        return (float(k[0]), float(k[1]), float(k[2]))


# ---------------------------------------------------------------------------------
# One episode
# ---------------------------------------------------------------------------------
def run_episode(controller="asmc", seconds=20.0, dt=1e-3, gain_source="fixed", seed=0, numpy_state=False):
    """Simulate the paper scenario for `seconds` with RK4 at `dt`.

    controller: "asmc" | "smc" | "pid"; gain_source: "fixed" (K = K0) | "nn_tuner".
    Returns a dict with rmse_x, rmse_y (Table 3), physics_steps, diverged, the final
    state and gains, and the wall time of the loop.
    """
    if controller not in ("asmc", "smc", "pid"):
        raise ValueError(f"controller must be asmc, smc or pid, got {controller!r}")
    if gain_source not in ("fixed", "nn_tuner"):
        raise ValueError(f"gain_source must be fixed or nn_tuner, got {gain_source!r}")
    n_steps = int(round(seconds / dt))
    per_metric = int(round(METRIC_PERIOD / dt))
    per_nn = int(round(NN_TS / dt))
    step = rk4_step_numpy if numpy_state else rk4_step

    # docs/model.md §2: everything zero except γ̂(0) = m0 R, α̂(0) = I0 R / L.
    y = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, GAMMA0, ALPHA0, 0.0, 0.0]
    if numpy_state:
        y = np.array(y)
    gains = K0
    tuner = NNTuner(seed) if gain_source == "nn_tuner" else None
    healthy = (1.0, 1.0)
    faulty = (K_R_FAULT, K_L_FAULT)

    def exo(t):
        return (reference(t), disturbance(t))

    ex0 = exo(0.0)
    # Table 3 metric: sample at t = 0 ...
    sx = (ex0[0][0] - y[0]) ** 2
    sy = (ex0[0][1] - y[1]) ** 2
    n_samples = 1
    diverged = False
    bound2 = DIVERGENCE_BOUND * DIVERGENCE_BOUND

    steps = 0
    start = time.perf_counter()
    for n in range(n_steps):
        t0 = n * dt
        kin = faulty if t0 >= T_FAULT else healthy  # fault flag held over the step
        if tuner is not None and n % per_nn == 0:
            # §8: sample with the gains of the previous interval.
            err = tracking_error(y[0], y[1], y[2], ex0[0])
            ref0 = ex0[0]
            v_c = ref0[3] * err[4] + gains[0] * err[0]
            w_c = ref0[4] + ref0[3] * (gains[1] * err[1] + gains[2] * err[3])
            gains = tuner.update(gains, v_c, w_c, (y[0], y[1], y[2]), err, ref0[3])
        exh = exo(t0 + 0.5 * dt)
        ex1 = exo((n + 1) * dt)
        y1 = step(y, dt, ex0, exh, ex1, gains, kin, controller)
        if not all(math.isfinite(v) for v in y1):
            diverged = True
            break
        # docs/model.md §6: clamp the estimates into their bounds after every step.
        y1[7] = min(max(y1[7], GAMMA_LO), GAMMA_HI)
        y1[8] = min(max(y1[8], ALPHA_LO), ALPHA_HI)
        y = y1
        ex0 = ex1
        steps += 1
        ex = ex1[0][0] - y[0]
        ey = ex1[0][1] - y[1]
        if steps % per_metric == 0:
            # ... and every 10 ms.
            sx += ex * ex
            sy += ey * ey
            n_samples += 1
        if ex * ex + ey * ey > bound2:
            diverged = True
            break
    wall = time.perf_counter() - start

    return {
        "controller": controller,
        "gain_source": gain_source,
        "seconds": seconds,
        "dt": dt,
        "rmse_x": math.sqrt(sx / n_samples),
        "rmse_y": math.sqrt(sy / n_samples),
        "physics_steps": steps,
        "diverged": diverged,
        "state": [float(v) for v in y],
        "gains": gains,
        "wall_seconds": wall,
        "steps_per_second": steps / wall if wall > 0 else float("nan"),
    }


@dataclass
class Args:
    all: bool = False
    """every controller (ASMC, SMC, PID) and gain source, T = 15 and 20 s, at full precision"""
    numpy_state: bool = False
    """time the variant whose RK4 state is a NumPy array"""


def parse_args(argv: Optional[Sequence[str]] = None) -> Args:
    """``Args`` from the command line (tyro: every field is a ``--flag``, its docstring the help)."""
    return tyro.cli(Args, args=argv, description=__doc__.split("\n\n")[0])


def main(argv: Optional[Sequence[str]] = None) -> None:
    args = parse_args(argv)
    if args.all:
        for ctrl in ("asmc", "smc", "pid"):
            for gs in ("fixed", "nn_tuner"):
                for T in (15.0, 20.0):
                    r = run_episode(ctrl, T, gain_source=gs)
                    print(
                        f"{ctrl:4s} {gs:8s} T={T:4.0f} rmse_x={r['rmse_x']:.17e} "
                        f"rmse_y={r['rmse_y']:.17e} steps={r['physics_steps']} "
                        f"K=({r['gains'][0]:.15g}, {r['gains'][1]:.15g}, {r['gains'][2]:.15g}) "
                        f"steps/s={r['steps_per_second']:.0f}"
                    )
        return
    r = run_episode("asmc", 20.0, 1e-3, numpy_state=args.numpy_state)
    print(
        f"ASMC, fixed gains K0, paper scenario, T = 20 s, RK4 dt = 1 ms{' (NumPy state)' if args.numpy_state else ''}"
    )
    print(f"rmse_x = {r['rmse_x']:.12f} m")
    print(f"rmse_y = {r['rmse_y']:.12f} m")
    print(f"physics steps = {r['physics_steps']}, diverged = {r['diverged']}")
    print(f"wall time = {r['wall_seconds']:.3f} s, {r['steps_per_second']:.0f} physics steps/s (time.perf_counter)")


if __name__ == "__main__":
    main(sys.argv[1:])
