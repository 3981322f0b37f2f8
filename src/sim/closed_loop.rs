//! The closed loop's continuous state and right-hand side (MODEL.md §2-7): the
//! faulty kinematics, the kinematic controller, the velocity loop (ASMC, SMC or PID),
//! the actuators and the dynamics, and the RK4 stages of one physics step.

use serde::{Deserialize, Serialize};

use super::config::SimConfig;
use crate::control::asmc::{self, AdaptBounds, AsmcConfig};
use crate::control::kinematic::{command, command_rate, tracking_error_sc, Gains};
use crate::control::pid::{self, PidConfig};
use crate::control::smc::smc_law;
use crate::control::{InnerController, VelocityFeedback};
use crate::fault::FaultEffect;
use crate::integrate;
use crate::math;
use crate::plant::{actuate, dynamics, wheel_torques, wheel_velocities, PlantConsts};
use crate::reference::{Heading, RefPoint};
use crate::scenario::Scenario;

// Indices of the continuous state (MODEL.md §2). ∫e_v, ∫e_w serve both the ASMC's
// PI surface and the PID's integrators: the same integral.
pub const X: usize = 0;
pub const Y: usize = 1;
pub const TH: usize = 2;
pub const V: usize = 3;
pub const W: usize = 4;
pub const IEV: usize = 5;
pub const IEW: usize = 6;
pub const GAM: usize = 7;
pub const ALP: usize = 8;
pub const XF1: usize = 9;
pub const XF2: usize = 10;
/// Length of the continuous state.
pub const N: usize = 11;

/// Exogenous signals at one instant (cached: RK4 needs three distinct times per step,
/// and the end of one step is the start of the next).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub(super) struct Exo {
    /// The reference with `theta` not filled in: the loop needs only cos θ_r, sin θ_r.
    pub(super) r: RefPoint,
    /// θ_r, resolved where the angle is needed (metrics, [`super::Sim::reference_point`]).
    pub(super) heading: Heading,
    /// The disturbance torques at this instant.
    pub(super) d: [f64; 2],
}

/// What is held constant over one physics step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Held {
    pub(super) gains: Gains,
    pub(super) fault: FaultEffect,
    pub(super) tau_agent: [f64; 2],
    /// Measurement error (measured − true) on (x, y, θ, v, w): the noise sample, or
    /// the filtered measurement's offset from the true state.
    pub(super) meas_err: [f64; 5],
    /// sin, cos of the heading error: the measured heading's sin/cos follow from the
    /// true one's by angle addition, one sincos per step instead of one per stage.
    pub(super) meas_err_trig: (f64, f64),
}

/// Algebraic outputs of the loop at one evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct LoopOutputs {
    /// Applied wheel torques (τ_R, τ_L) [N m], disturbance included.
    pub tau: [f64; 2],
    /// Kinematic command (v_c, w_c).
    pub vc: f64,
    pub wc: f64,
    /// A commanded wheel torque was at or beyond the torque limit.
    pub saturated: bool,
    /// Commanded wheel torques after the limit, before any actuator fault [N m].
    pub tau_cmd: [f64; 2],
}

/// The constant part of the loop for one episode.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub(super) struct Loop {
    pub(super) plant: PlantConsts,
    inner: InnerController,
    classical: bool,
    asmc: AsmcConfig,
    /// The ASMC's projection bounds on γ̂, α̂ (MODEL.md §6).
    pub(super) bounds: AdaptBounds,
    gamma0: f64,
    alpha0: f64,
    pid: PidConfig,
    /// Per-wheel torque limit [N m] (f64::MAX: none).
    limit: f64,
    /// The sliding-mode loops feed back the faulty wheels' velocities (eq. 11-12).
    #[serde(default)]
    wheel_feedback: bool,
}

impl Loop {
    /// The constant part of the loop for scenario `sc` under `cfg`.
    pub(super) fn new(cfg: &SimConfig, sc: &Scenario) -> Loop {
        let (gamma0, alpha0) = cfg.asmc.initial_estimates();
        Loop {
            plant: PlantConsts::new(&sc.params, cfg.u2_gain),
            inner: cfg.inner_controller,
            classical: cfg.classical(),
            asmc: cfg.asmc,
            bounds: cfg.asmc.bounds(),
            gamma0,
            alpha0,
            pid: cfg.pid,
            // f64::MAX, not infinity: the state must serialise to JSON (pickling).
            limit: sc.torque_limit.unwrap_or(f64::MAX),
            wheel_feedback: cfg.velocity_feedback == VelocityFeedback::Wheels
                && cfg.inner_controller != InnerController::Pid,
        }
    }

    /// The closed loop's right-hand side (MODEL.md §4-7); `(s, c)` = sin, cos of y[TH].
    #[inline(always)]
    pub(super) fn rhs(
        &self,
        exo: &Exo,
        y: &[f64; N],
        (s, c): (f64, f64),
        h: &Held,
    ) -> ([f64; N], LoopOutputs) {
        let mut dy = [0.0; N];
        // Faulty kinematics of the true state (eq. 11-12): ẋ = v_k cos θ, ẏ = v_k sin θ, θ̇ = w_k.
        let [vk, wk] = wheel_velocities(&self.plant, y[V], y[W], h.fault.kin);
        let pose_dot = [vk * c, vk * s, wk];
        dy[X] = pose_dot[0];
        dy[Y] = pose_dot[1];
        dy[TH] = pose_dot[2];
        let mut out = LoopOutputs::default();
        let tau_cmd = if self.classical {
            let xm = y[X] + h.meas_err[0];
            let ym = y[Y] + h.meas_err[1];
            // Healthy wheels: exactly the dynamic model's (v_k differs from v by rounding).
            let (vf, wf) = if self.wheel_feedback && h.fault.kin != [1.0, 1.0] {
                (vk, wk)
            } else {
                (y[V], y[W])
            };
            let vm = vf + h.meas_err[3];
            let wm = wf + h.meas_err[4];
            let e = if h.meas_err[2] == 0.0 {
                tracking_error_sc(xm, ym, s, c, &exo.r)
            } else {
                let (sn, cn) = h.meas_err_trig;
                tracking_error_sc(xm, ym, s * cn + c * sn, c * cn - s * sn, &exo.r)
            };
            let (vc, wc) = command(&e, &exo.r, &h.gains); // eq. 46
            out.vc = vc;
            out.wc = wc;
            let ev = vc - vm; // eq. 64
            let ew = wc - wm;
            dy[IEV] = ev;
            dy[IEW] = ew;
            let u = match self.inner {
                InnerController::Asmc | InnerController::Smc => {
                    let (vcd, wcd) = command_rate(&e, &exo.r, &h.gains, pose_dot);
                    let s = asmc::surfaces(&self.asmc, [ev, ew], [y[IEV], y[IEW]], vcd, wcd);
                    if self.inner == InnerController::Asmc {
                        let a = asmc::adaptation(&self.asmc, &self.bounds, &s, y[GAM], y[ALP]);
                        dy[GAM] = a[0];
                        dy[ALP] = a[1];
                        asmc::law(&self.asmc, &self.bounds, &s, y[GAM], y[ALP]) // eq. 76
                    } else {
                        smc_law(&self.asmc, &self.bounds, &s, self.gamma0, self.alpha0)
                    }
                }
                InnerController::Pid => {
                    let (u1, d1) = pid::channel(&self.pid.linear, ev, y[IEV], y[XF1]);
                    let (u2, d2) = pid::channel(&self.pid.angular, ew, y[IEW], y[XF2]);
                    dy[XF1] = d1;
                    dy[XF2] = d2;
                    [u1, u2]
                }
            };
            wheel_torques(u) // eq. 37
        } else {
            h.tau_agent
        };
        out.saturated = tau_cmd[0].abs() >= self.limit || tau_cmd[1].abs() >= self.limit;
        out.tau_cmd = [
            tau_cmd[0].clamp(-self.limit, self.limit),
            tau_cmd[1].clamp(-self.limit, self.limit),
        ];
        let (ua, tau) = actuate(tau_cmd, self.limit, &h.fault, exo.d);
        let acc = dynamics(&self.plant, y[V], y[W], ua); // eq. 44
        dy[V] = acc[0];
        dy[W] = acc[1];
        out.tau = tau;
        (dy, out)
    }
}

/// One physics step's right-hand side for [`crate::integrate::rk4`]: the loop with what is held over the
/// step, the exogenous signals at t, t + h/2 and t + h, and sin, cos θ at t.
///
/// The signals at t + h/2 and t + h are evaluated after the first and the second stage:
/// they do not depend on the state, so the processor overlaps them with the stages'
/// dependency chains instead of running them up front.
pub(super) struct StepRhs<'a> {
    pub(super) closed_loop: &'a Loop,
    pub(super) scenario: &'a Scenario,
    pub(super) held: Held,
    /// t + h/2 and t + h.
    pub(super) t_half: f64,
    pub(super) t1: f64,
    pub(super) exo: [Exo; 3],
    /// sin θ, cos θ at t.
    pub(super) trig0: (f64, f64),
    /// Algebraic outputs of the first stage (those at t).
    pub(super) out0: LoopOutputs,
}

impl integrate::Stages<N> for StepRhs<'_> {
    #[inline(always)]
    fn eval<const STAGE: usize>(&mut self, _t: f64, y: &[f64; N]) -> [f64; N] {
        let (exo, trig) = match STAGE {
            0 => (&self.exo[0], self.trig0),
            1 | 2 => (&self.exo[1], math::sin_cos(y[TH])),
            _ => (&self.exo[2], math::sin_cos(y[TH])),
        };
        let (dy, out) = self.closed_loop.rhs(exo, y, trig, &self.held);
        match STAGE {
            0 => {
                self.out0 = out;
                self.exo[1] = exo_at(self.scenario, self.t_half);
            }
            1 => self.exo[2] = exo_at(self.scenario, self.t1),
            _ => {}
        }
        dy
    }
}

/// The exogenous signals of `sc` at time t.
#[inline(always)]
pub(super) fn exo_at(sc: &Scenario, t: f64) -> Exo {
    let (r, heading) = sc.reference.eval_deferred(t);
    Exo {
        r,
        heading,
        d: match &sc.disturbance {
            Some(d) => d.at(t),
            None => [0.0; 2],
        },
    }
}
