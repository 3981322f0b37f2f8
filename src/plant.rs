//! The plant: the body velocities of the faulty wheels that drive the kinematics (the
//! paper's fault, eq. 11-12), the actuator chain (torque limit, torque faults,
//! disturbance) and the dynamic model (eq. 37, 44).
//! Pure functions of their arguments: no state, no randomness.

use serde::{Deserialize, Serialize};

use crate::fault::FaultEffect;
use crate::params::RobotParams;
use crate::simd::{lanewise, Real};

/// How u2 enters the angular dynamics (docs/model.md §7 switch).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum U2Gain {
    /// ẇ = ((L/R) u2 − m_c d w v) / I0: torque arm L, consistent with eq. 68 and 75.
    #[default]
    LOverR,
    /// ẇ = (u2/R − m_c d w v) / I0 as eq. 44 prints it.
    Printed,
}

/// Precomputed constants of eq. 44 for one robot (`T = f64`) or one per lane.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PlantConsts<T = f64> {
    pub r: T,
    pub l: T,
    pub m0: T,
    pub i0: T,
    /// m_c d, the coupling coefficient.
    pub mcd: T,
    /// Gain on u2 in ẇ: L/R or 1/R.
    pub u2_gain: T,
    /// 1/R, 1/m0, 1/I0, R/(2L): divisions hoisted out of the hot path.
    pub inv_r: T,
    pub inv_m0: T,
    pub inv_i0: T,
    pub r_over_2l: T,
}

lanewise!(PlantConsts {
    r,
    l,
    m0,
    i0,
    mcd,
    u2_gain,
    inv_r,
    inv_m0,
    inv_i0,
    r_over_2l
});

impl PlantConsts {
    pub fn new(p: &RobotParams, u2: U2Gain) -> PlantConsts {
        PlantConsts {
            r: p.r,
            l: p.l,
            m0: p.m0(),
            i0: p.i0(),
            mcd: p.mc * p.d,
            u2_gain: match u2 {
                U2Gain::LOverR => p.l / p.r,
                U2Gain::Printed => 1.0 / p.r,
            },
            inv_r: 1.0 / p.r,
            inv_m0: 1.0 / p.m0(),
            inv_i0: 1.0 / p.i0(),
            r_over_2l: 0.5 * p.r / p.l,
        }
    }
}

/// Body velocities (v_k, w_k) the faulty wheels produce (eq. 11-12): φ̇_R,L = (v ± L w)/R,
/// v_k = (R/2)(k_R φ̇_R + k_L φ̇_L), w_k = (R/2L)(k_R φ̇_R − k_L φ̇_L).
#[inline(always)]
pub fn wheel_velocities<T: Real>(c: &PlantConsts<T>, v: T, w: T, kin: [T; 2]) -> [T; 2] {
    let phi_r = (v + c.l * w) * c.inv_r;
    let phi_l = (v - c.l * w) * c.inv_r;
    let a = kin[0] * phi_r;
    let b = kin[1] * phi_l;
    [T::splat(0.5) * c.r * (a + b), c.r_over_2l * (a - b)]
}

/// Splits (u1, u2) into wheel torques: τ_R = (u1 + u2)/2, τ_L = (u1 − u2)/2 (eq. 37).
#[inline(always)]
pub fn wheel_torques<T: Real>(u: [T; 2]) -> [T; 2] {
    let half = T::splat(0.5);
    [half * (u[0] + u[1]), half * (u[0] - u[1])]
}

/// Inverse of [`wheel_torques`]: u1 = τ_R + τ_L, u2 = τ_R − τ_L (eq. 37).
#[inline(always)]
pub fn generalized_inputs<T: Real>(tau: [T; 2]) -> [T; 2] {
    [tau[0] + tau[1], tau[0] - tau[1]]
}

/// The actuator chain from commanded wheel torques to the applied (u1a, u2a):
/// saturation at ±limit (`f64::MAX`: none), then the torque fault (gain, bias), then
/// the additive disturbance Δ on (u1, u2). Returns (u_applied, τ_applied), where
/// τ_applied are the wheel torques of u_applied (disturbance included, as docs/model.md §7
/// defines them).
///
/// Branch-free (the lanes take the same path): a healthy wheel is ×1 + 0, no limit a
/// clamp at ±f64::MAX. The same numbers as skipping them, except the sign of an exactly
/// zero torque.
#[inline(always)]
pub fn actuate<T: Real>(
    tau_cmd: [T; 2],
    limit: T,
    f: &FaultEffect<T>,
    dist: [T; 2],
) -> ([T; 2], [T; 2]) {
    let mut tau = [T::splat(0.0); 2];
    for i in 0..2 {
        tau[i] = tau_cmd[i].clamp(-limit, limit) * f.torque_gain[i] + f.torque_bias[i];
    }
    let u0 = generalized_inputs(tau);
    let ua = [u0[0] + dist[0], u0[1] + dist[1]];
    (ua, wheel_torques(ua))
}

/// Dynamic model (eq. 44 with docs/model.md §7's L/R): (v̇, ẇ).
/// v̇ = (u1a/R + m_c d w²)/m0, ẇ = (g2 u2a − m_c d w v)/I0.
#[inline(always)]
pub fn dynamics<T: Real>(c: &PlantConsts<T>, v: T, w: T, ua: [T; 2]) -> [T; 2] {
    [
        (ua[0] * c.inv_r + c.mcd * w * w) * c.inv_m0,
        (c.u2_gain * ua[1] - c.mcd * w * v) * c.inv_i0,
    ]
}

/// Kinetic energy ½ m0 v² + ½ I0 w², conserved with zero input.
#[inline]
pub fn kinetic_energy(c: &PlantConsts, v: f64, w: f64) -> f64 {
    0.5 * c.m0 * v * v + 0.5 * c.i0 * w * w
}
