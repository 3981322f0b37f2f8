//! The paper's neural-network gain tuner (eq. 47-63; docs/model.md §8), the baseline.
//!
//! A 2-input, `HIDDEN`-unit, 3-output sigmoid network learns online to predict the
//! pose from the kinematic command (v_c, w_c); its finite-difference Jacobian
//! ∂pose/∂(v_c, w_c) (eq. 62) drives a gradient step on the gains (eq. 53, 63).

use std::f64::consts::PI;

use rand::Rng;
use serde::{Deserialize, Serialize};

use super::kinematic::{wrap_angle, Gains, TrackingError};
use crate::error::{require_non_negative, require_positive, DdmrError, Result};

/// Hidden units (docs/model.md §8: 10).
pub const HIDDEN: usize = 10;

/// Every constant docs/model.md §8 fills in.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NnTunerConfig {
    /// Sample time Ts \[s\] (0.01).
    pub sample_time: f64,
    /// Input scaling: in = (input_scale\[0\]·v_c, input_scale\[1\]·w_c) (0.5, 0.2).
    pub input_scale: [f64; 2],
    /// Pose normalisation box: lower corner (x, y, θ) (−5, −3, −π).
    pub target_lo: [f64; 3],
    /// Upper corner (25, 3, π).
    pub target_hi: [f64; 3],
    /// Normalised targets are clipped into [clip, 1 − clip] (0.01).
    pub target_clip: f64,
    /// Initial weights ~ U(−init_range, init_range) (0.5).
    pub init_range: f64,
    /// Learning rate ζ (0.1).
    pub learning_rate: f64,
    /// Momentum δ (0.5).
    pub momentum: f64,
    /// Jacobian entries clipped to ±jacobian_clip (10).
    pub jacobian_clip: f64,
    /// A Jacobian column is kept when |Δu_j| < min_du (1e-4).
    pub min_du: f64,
    /// Cost weights g = diag(g_x, g_y, g_θ) of eq. 47 (1, 1, 1).
    pub g: [f64; 3],
    /// Gain step η_K of eq. 63: K ← K − η_K · K0 ⊙ ∂J/∂K (3e-4).
    pub gain_rate: f64,
    /// Gains clamped into [gain_min · K0, gain_max · K0] (0.1, 10).
    pub gain_min: f64,
    pub gain_max: f64,
}

impl Default for NnTunerConfig {
    fn default() -> Self {
        NnTunerConfig {
            sample_time: 0.01,
            input_scale: [0.5, 0.2],
            target_lo: [-5.0, -3.0, -PI],
            target_hi: [25.0, 3.0, PI],
            target_clip: 0.01,
            init_range: 0.5,
            learning_rate: 0.1,
            momentum: 0.5,
            jacobian_clip: 10.0,
            min_du: 1e-4,
            g: [1.0, 1.0, 1.0],
            gain_rate: 3e-4,
            gain_min: 0.1,
            gain_max: 10.0,
        }
    }
}

impl NnTunerConfig {
    pub fn validate(&self) -> Result<()> {
        require_positive("nn_tuner.sample_time", self.sample_time)?;
        for i in 0..3 {
            if !(self.target_hi[i] > self.target_lo[i]) {
                return Err(DdmrError::config(
                    "nn_tuner.target_hi",
                    format!("{:?}", self.target_hi),
                    "each entry must exceed target_lo's",
                ));
            }
        }
        if !(0.0..0.5).contains(&self.target_clip) {
            return Err(DdmrError::config(
                "nn_tuner.target_clip",
                self.target_clip,
                "must lie in [0, 0.5)",
            ));
        }
        require_non_negative("nn_tuner.init_range", self.init_range)?;
        require_non_negative("nn_tuner.learning_rate", self.learning_rate)?;
        if !(0.0..1.0).contains(&self.momentum) {
            return Err(DdmrError::config(
                "nn_tuner.momentum",
                self.momentum,
                "must lie in [0, 1)",
            ));
        }
        require_positive("nn_tuner.jacobian_clip", self.jacobian_clip)?;
        require_non_negative("nn_tuner.min_du", self.min_du)?;
        require_non_negative("nn_tuner.gain_rate", self.gain_rate)?;
        require_positive("nn_tuner.gain_min", self.gain_min)?;
        if !(self.gain_max >= self.gain_min && self.gain_max.is_finite()) {
            return Err(DdmrError::config(
                "nn_tuner.gain_max",
                self.gain_max,
                "must be finite and >= gain_min",
            ));
        }
        Ok(())
    }
}

#[inline]
fn sigmoid(x: f64) -> f64 {
    1.0 / (1.0 + (-x).exp())
}

/// The tuner's state: network weights, momentum terms and the previous sample.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NnTuner {
    /// Hidden layer V (eq. 55, Whi) and biases v0.
    v: [[f64; 2]; HIDDEN],
    v0: [f64; HIDDEN],
    /// Output layer W (Woh) and biases w0.
    w: [[f64; HIDDEN]; 3],
    w0: [f64; 3],
    /// Last weight changes, for the momentum term.
    dv: [[f64; 2]; HIDDEN],
    dv0: [f64; HIDDEN],
    dw: [[f64; HIDDEN]; 3],
    dw0: [f64; 3],
    /// Previous prediction ŷ_{k−1} and command u_{k−1} = (v_c, w_c); None before the first sample.
    prev: Option<([f64; 3], [f64; 2])>,
    /// Jacobian ∂ŷ/∂u (eq. 62), 3×2.
    jac: [[f64; 2]; 3],
}

/// What one tuner sample reads: the kinematic command (v_c, w_c) computed with the
/// current gains, the measured pose, the tracking error and the reference speed v_r.
#[derive(Debug, Clone, Copy)]
pub struct Sample<'a> {
    pub command: [f64; 2],
    pub pose: [f64; 3],
    pub error: &'a TrackingError,
    pub v_r: f64,
}

impl NnTuner {
    /// Fresh network with weights drawn U(−r, r) from `rng` (the episode's seeded stream).
    pub fn new<R: Rng + ?Sized>(cfg: &NnTunerConfig, rng: &mut R) -> NnTuner {
        let r = cfg.init_range;
        let mut u = || crate::rng::uniform(rng, -r, r);
        let mut v = [[0.0; 2]; HIDDEN];
        let mut v0 = [0.0; HIDDEN];
        let mut w = [[0.0; HIDDEN]; 3];
        let mut w0 = [0.0; 3];
        for row in v.iter_mut() {
            row[0] = u();
            row[1] = u();
        }
        for b in v0.iter_mut() {
            *b = u();
        }
        for row in w.iter_mut() {
            for x in row.iter_mut() {
                *x = u();
            }
        }
        for b in w0.iter_mut() {
            *b = u();
        }
        NnTuner {
            v,
            v0,
            w,
            w0,
            dv: [[0.0; 2]; HIDDEN],
            dv0: [0.0; HIDDEN],
            dw: [[0.0; HIDDEN]; 3],
            dw0: [0.0; 3],
            prev: None,
            jac: [[0.0; 2]; 3],
        }
    }

    /// One tuner sample (docs/model.md §8 steps 1-6) at what `s` measured, from the gains
    /// `k` (started from `k0`). Returns the gains for the next interval.
    pub fn update(&mut self, cfg: &NnTunerConfig, k: &Gains, k0: &Gains, s: &Sample) -> Gains {
        let [vc, wc] = s.command;
        let (pose, e, v_r) = (s.pose, s.error, s.v_r);
        // 1. Input and normalised target.
        let input = [cfg.input_scale[0] * vc, cfg.input_scale[1] * wc];
        let pose_w = [pose[0], pose[1], wrap_angle(pose[2])];
        let mut target = [0.0; 3];
        for i in 0..3 {
            let t = (pose_w[i] - cfg.target_lo[i]) / (cfg.target_hi[i] - cfg.target_lo[i]);
            target[i] = t.clamp(cfg.target_clip, 1.0 - cfg.target_clip);
        }
        // 2. Forward pass (eq. 55-56).
        let mut h = [0.0; HIDDEN];
        for l in 0..HIDDEN {
            h[l] = sigmoid(self.v[l][0] * input[0] + self.v[l][1] * input[1] + self.v0[l]);
        }
        let mut o = [0.0; 3];
        for i in 0..3 {
            let mut z = self.w0[i];
            for l in 0..HIDDEN {
                z += self.w[i][l] * h[l];
            }
            o[i] = sigmoid(z);
        }
        let mut y_hat = [0.0; 3];
        for i in 0..3 {
            y_hat[i] = cfg.target_lo[i] + (cfg.target_hi[i] - cfg.target_lo[i]) * o[i];
        }
        // 3. One back-propagation step with momentum (eq. 58-61), biases included.
        // δ_i = σ'(·) e_i with e_i = Y_i − y_i (eq. 59); ∂E/∂W_il = −δ_i h_l.
        let mut delta_o = [0.0; 3];
        for i in 0..3 {
            delta_o[i] = o[i] * (1.0 - o[i]) * (target[i] - o[i]);
        }
        let mut delta_h = [0.0; HIDDEN];
        for l in 0..HIDDEN {
            let mut back = 0.0;
            for i in 0..3 {
                back += delta_o[i] * self.w[i][l];
            }
            delta_h[l] = h[l] * (1.0 - h[l]) * back;
        }
        let (zeta, mom) = (cfg.learning_rate, cfg.momentum);
        for i in 0..3 {
            for l in 0..HIDDEN {
                let d = zeta * delta_o[i] * h[l] + mom * self.dw[i][l];
                self.w[i][l] += d;
                self.dw[i][l] = d;
            }
            let d = zeta * delta_o[i] + mom * self.dw0[i];
            self.w0[i] += d;
            self.dw0[i] = d;
        }
        for l in 0..HIDDEN {
            for j in 0..2 {
                let d = zeta * delta_h[l] * input[j] + mom * self.dv[l][j];
                self.v[l][j] += d;
                self.dv[l][j] = d;
            }
            let d = zeta * delta_h[l] + mom * self.dv0[l];
            self.v0[l] += d;
            self.dv0[l] = d;
        }
        // 4. Finite-difference Jacobian (eq. 62), column by column.
        let u = [vc, wc];
        if let Some((y_prev, u_prev)) = self.prev {
            for j in 0..2 {
                let du = u[j] - u_prev[j];
                if du.abs() >= cfg.min_du {
                    for i in 0..3 {
                        self.jac[i][j] = ((y_hat[i] - y_prev[i]) / du)
                            .clamp(-cfg.jacobian_clip, cfg.jacobian_clip);
                    }
                }
            }
        }
        self.prev = Some((y_hat, u));
        // 5. ∂J/∂K = −e_pᵀ g Rot(θ) Jac D (eq. 53-54), D = [[x_e,0,0],[0, v_r y_e, v_r sin θ_e]].
        let ep = [e.xe, e.ye, e.the()];
        let (s, c) = (e.s, e.c);
        // row = e_pᵀ g Rot(θ), Rot(θ) of eq. 2.
        let eg = [ep[0] * cfg.g[0], ep[1] * cfg.g[1], ep[2] * cfg.g[2]];
        let row = [eg[0] * c - eg[1] * s, eg[0] * s + eg[1] * c, eg[2]];
        let mut rj = [0.0; 2];
        for j in 0..2 {
            rj[j] = row[0] * self.jac[0][j] + row[1] * self.jac[1][j] + row[2] * self.jac[2][j];
        }
        let grad = [-rj[0] * e.xe, -rj[1] * v_r * e.ye, -rj[1] * v_r * e.sin_the];
        // 6. Gain step (eq. 63) with clamping.
        let k0a = k0.as_array();
        let ka = k.as_array();
        let mut next = [0.0; 3];
        for i in 0..3 {
            next[i] = (ka[i] - cfg.gain_rate * k0a[i] * grad[i])
                .clamp(cfg.gain_min * k0a[i], cfg.gain_max * k0a[i]);
        }
        Gains::from_array(next)
    }
}
