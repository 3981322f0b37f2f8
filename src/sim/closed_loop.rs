//! The closed loop's continuous state and right-hand side (docs/model.md §2-7): the
//! faulty kinematics, the kinematic controller, the velocity loop (ASMC, SMC or PID),
//! the actuators and the dynamics, and the RK4 stages of one physics step.

use serde::{Deserialize, Serialize};

use super::config::SimConfig;
use super::exo_table::ExoKey;
use crate::control::asmc::AdaptBounds;
use crate::control::kinematic::{command, command_rate, tracking_error_sc, Gains, TrackingError};
use crate::control::{Law, LoopInput, LoopStates, VelocityFeedback, VelocityLoop, WithLoop};
use crate::disturbance::disturbance_at;
use crate::elementary::Elementary;
use crate::fault::FaultEffect;
use crate::integrate;
use crate::plant::{actuate, dynamics, wheel_torques, wheel_velocities, PlantConsts};
use crate::reference::{Heading, Poly, RefKind, RefParams, RefPoint};
use crate::scenario::Scenario;
use crate::simd::{lanewise, Lanewise, Mask, Real, MAX_LANES};

// Indices of the continuous state (docs/model.md §2). ∫e_v, ∫e_w serve both the ASMC's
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

/// The indices of the pair of states a velocity loop owns.
#[inline(always)]
fn own_states(s: LoopStates) -> [usize; 2] {
    match s {
        LoopStates::Estimates => [GAM, ALP],
        LoopStates::Filters => [XF1, XF2],
    }
}

/// Exogenous signals at one instant (cached: RK4 needs three distinct times per step,
/// and the end of one step is the start of the next): one robot's or one per lane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Exogenous<T: Real = f64> {
    /// The reference with `theta` not filled in: the loop needs only cos θ_r, sin θ_r.
    pub(super) r: RefPoint<T>,
    /// θ_r, resolved where the angle is needed (metrics, [`super::Sim::reference_point`]).
    pub(super) heading: Heading<T>,
    /// The disturbance torques at this instant.
    pub(super) d: [T; 2],
}

lanewise!(Exogenous { r, heading, d });

impl Default for Exogenous {
    fn default() -> Exogenous {
        Exogenous {
            r: RefPoint::default(),
            heading: Heading::default(),
            d: [0.0; 2],
        }
    }
}

/// What the exogenous signals are made of, for one episode (or one per lane): the
/// reference's parameters with its constants along the path, and the disturbance's
/// amplitudes, frequencies and phases (amplitude 0 without one: the same arithmetic
/// for every robot).
#[derive(Debug, Clone, Copy)]
pub(super) struct ExogenousParams<T: Real = f64> {
    reference: ExoRef<T>,
    /// amplitude, frequency, phase of (Δ1, Δ2).
    dist: [[T; 2]; 3],
}

/// The reference of [`ExogenousParams`]: lanes of one kind are evaluated together; lanes of
/// several kinds one at a time (the same bits either way).
#[derive(Debug, Clone, Copy)]
// Built once per control period on the stack: the size does not matter.
#[allow(clippy::large_enum_variant)]
enum ExoRef<T: Real> {
    Uniform(RefParams<T>),
    Mixed([RefParams<f64>; MAX_LANES]),
}

impl Default for ExogenousParams {
    /// A placeholder (a Sim's restore rebuilds it from the scenario).
    fn default() -> ExogenousParams {
        ExogenousParams::new(&Scenario::paper())
    }
}

impl ExogenousParams {
    /// The exogenous signals of scenario `sc` (the loop's sin and cos: [`Poly`]).
    pub(super) fn new(sc: &Scenario) -> ExogenousParams {
        let dist = match &sc.disturbance {
            Some(d) => [d.amplitude, d.frequency, d.phase],
            None => [[0.0; 2]; 3],
        };
        ExogenousParams {
            reference: ExoRef::Uniform(sc.reference.params::<Poly>()),
            dist,
        }
    }

    /// The kind of reference formula (lanes of one kind step together).
    pub(super) fn kind(&self) -> RefKind {
        self.reference().kind
    }

    /// The parameters' bit patterns ([`super::exo_table::ExoTable`]'s key); `None` for
    /// lanes of several reference kinds.
    pub(super) fn key(&self) -> Option<ExoKey> {
        let ExoRef::Uniform(r) = &self.reference else {
            return None;
        };
        let (kind, p) = r.bits();
        let d = self.dist;
        let mut k = [0u64; 12];
        k[..6].copy_from_slice(&p);
        for (j, v) in d.iter().flatten().enumerate() {
            k[6 + j] = v.to_bits();
        }
        Some((kind as u8, k))
    }

    fn reference(&self) -> &RefParams<f64> {
        match &self.reference {
            ExoRef::Uniform(p) => p,
            ExoRef::Mixed(p) => &p[0],
        }
    }
}

impl<T: Real> ExogenousParams<T> {
    /// Lane i holds `lanes(i)` (not [`Lanewise`]: lanes of several reference kinds keep
    /// one robot's parameters each).
    pub(super) fn gather(lanes: impl Fn(usize) -> ExogenousParams) -> ExogenousParams<T> {
        let kind = lanes(0).reference().kind;
        let uniform = (1..T::LANES).all(|i| lanes(i).reference().kind == kind);
        let reference = if uniform {
            ExoRef::Uniform(RefParams::gather(kind, |i| *lanes(i).reference()))
        } else {
            let mut m = [*lanes(0).reference(); MAX_LANES];
            for (i, p) in m.iter_mut().enumerate().take(T::LANES) {
                *p = *lanes(i).reference();
            }
            ExoRef::Mixed(m)
        };
        ExogenousParams {
            reference,
            dist: Lanewise::gather(|i| lanes(i).dist),
        }
    }

    /// The exogenous signals at time t: Δ_i = amplitude_i sin(frequency_i t + phase_i)
    /// (docs/model.md §7) and the reference (docs/model.md §3).
    #[inline(always)]
    pub(super) fn at(&self, t: T) -> Exogenous<T> {
        let (r, heading) = match &self.reference {
            ExoRef::Uniform(p) => p.eval::<Poly>(t),
            ExoRef::Mixed(p) => {
                let mut pt = [RefPoint::default(); MAX_LANES];
                let mut hd = [Heading::default(); MAX_LANES];
                for i in 0..T::LANES {
                    (pt[i], hd[i]) = p[i].eval::<Poly>(t.lane(i));
                }
                (RefPoint::gather(|i| pt[i]), Heading::gather(|i| hd[i]))
            }
        };
        Exogenous {
            r,
            heading,
            d: disturbance_at(&self.dist, t),
        }
    }
}

/// What is held constant over one physics step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct StepInputs<T: Real = f64> {
    pub(super) gains: Gains<T>,
    pub(super) fault: FaultEffect<T>,
    pub(super) tau_agent: [T; 2],
    /// Measurement error (measured − true) on (x, y, θ, v, w): the noise sample, or
    /// the filtered measurement's offset from the true state.
    pub(super) meas_err: [T; 5],
    /// sin, cos of the heading error: the measured heading's sin/cos follow from the
    /// true one's by angle addition, one sincos per step instead of one per stage.
    pub(super) meas_err_trig: (T, T),
}

impl<T: Real> StepInputs<T> {
    /// What is held over a step with gains `gains`, fault effect `fault`, the agent's
    /// torques and the sensors' measurement error.
    #[inline(always)]
    pub(super) fn new(
        gains: Gains<T>,
        fault: FaultEffect<T>,
        tau_agent: [T; 2],
        meas_err: [T; 5],
    ) -> StepInputs<T> {
        StepInputs {
            gains,
            fault,
            tau_agent,
            meas_err,
            // Used only where the heading error is not zero (skipping it changes no bit).
            meas_err_trig: if meas_err[2].eq(T::splat(0.0)).all() {
                (T::splat(0.0), T::splat(1.0))
            } else {
                meas_err[2].sin_cos()
            },
        }
    }
}

/// Algebraic outputs of the loop at one evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(bound(
    serialize = "T: Serialize, T::Mask: Serialize",
    deserialize = "T: Deserialize<'de>, T::Mask: Deserialize<'de>"
))]
pub struct LoopOutputs<T: Real = f64> {
    /// Applied wheel torques (τ_R, τ_L) [N m], disturbance included.
    pub tau: [T; 2],
    /// Kinematic command (v_c, w_c).
    pub vc: T,
    pub wc: T,
    /// A commanded wheel torque was at or beyond the torque limit.
    pub saturated: T::Mask,
    /// Commanded wheel torques after the limit, before any actuator fault [N m].
    pub tau_cmd: [T; 2],
}

lanewise!(LoopOutputs {
    tau,
    vc,
    wc,
    saturated,
    tau_cmd
});

/// The constant part of the loop for one episode: what the configuration fixes for
/// every robot of a batch, and (`plant`, `limit`) what the scenario gives each. Not
/// saved with a state: [`LoopConstants::new`] rebuilds it from the config and the scenario.
#[derive(Debug, Clone, Copy)]
pub(super) struct LoopConstants {
    pub(super) plant: PlantConsts,
    /// The velocity loop and its constants.
    law: Law,
    classical: bool,
    /// The projection bounds on γ̂, α̂ (docs/model.md §6), which every physics step
    /// clamps the estimates into.
    pub(super) bounds: AdaptBounds,
    /// Per-wheel torque limit [N m] (f64::MAX: none).
    pub(super) limit: f64,
    /// The sliding-mode loops feed back the faulty wheels' velocities (eq. 11-12).
    wheel_feedback: bool,
}

impl Default for LoopConstants {
    /// The default config's loop under the paper's scenario (what a state's episode
    /// holds until [`LoopConstants::new`] rebuilds it).
    fn default() -> LoopConstants {
        LoopConstants::new(&SimConfig::default(), &Scenario::paper())
    }
}

/// The per-robot constants of [`LoopConstants`], one per lane.
#[derive(Debug, Clone, Copy)]
pub(super) struct LoopLanes<T: Real> {
    pub(super) plant: PlantConsts<T>,
    pub(super) limit: T,
}

lanewise!(LoopLanes { plant, limit });

impl LoopConstants {
    /// The constant part of the loop for scenario `sc` under `cfg`.
    pub(super) fn new(cfg: &SimConfig, sc: &Scenario) -> LoopConstants {
        let law = cfg.inner_controller.law(&cfg.loop_configs());
        LoopConstants {
            plant: PlantConsts::new(&sc.params, cfg.u2_gain),
            law,
            classical: cfg.classical(),
            bounds: cfg.asmc.bounds(),
            limit: sc.torque_limit.unwrap_or(f64::MAX),
            wheel_feedback: cfg.velocity_feedback == VelocityFeedback::Wheels
                && law.wheel_feedback(),
        }
    }

    /// This episode's per-robot constants as a one-robot [`LoopLanes`].
    #[inline(always)]
    pub(super) fn lanes(&self) -> LoopLanes<f64> {
        LoopLanes {
            plant: self.plant,
            limit: self.limit,
        }
    }

    /// The closed loop's right-hand side (docs/model.md §4-7) for the robots of `lp`;
    /// `(s, c)` = sin, cos of y[TH].
    #[inline(always)]
    pub(super) fn rhs<T: Real>(
        &self,
        lp: &LoopLanes<T>,
        exo: &Exogenous<T>,
        y: &[T; N],
        (s, c): (T, T),
        h: &StepInputs<T>,
    ) -> ([T; N], LoopOutputs<T>) {
        let k = T::splat;
        let zero = k(0.0);
        let mut dy = [zero; N];
        // Faulty kinematics of the true state (eq. 11-12): ẋ = v_k cos θ, ẏ = v_k sin θ, θ̇ = w_k.
        let [vk, wk] = wheel_velocities(&lp.plant, y[V], y[W], h.fault.kin);
        let pose_dot = [vk * c, vk * s, wk];
        dy[X] = pose_dot[0];
        dy[Y] = pose_dot[1];
        dy[TH] = pose_dot[2];
        let (mut vc_out, mut wc_out) = (zero, zero);
        let tau_cmd = if self.classical {
            let xm = y[X] + h.meas_err[0];
            let ym = y[Y] + h.meas_err[1];
            // Healthy wheels: exactly the dynamic model's (v_k differs from v by rounding).
            let (vf, wf) = if self.wheel_feedback {
                let faulty = h.fault.kin[0].ne(k(1.0)) | h.fault.kin[1].ne(k(1.0));
                (T::select(faulty, vk, y[V]), T::select(faulty, wk, y[W]))
            } else {
                (y[V], y[W])
            };
            let vm = vf + h.meas_err[3];
            let wm = wf + h.meas_err[4];
            // The measured heading's sin and cos (exactly the true ones without error).
            let (sn, cn) = h.meas_err_trig;
            let exact = h.meas_err[2].eq(zero);
            let sm = T::select(exact, s, s * cn + c * sn);
            let cm = T::select(exact, c, c * cn - s * sn);
            let e = tracking_error_sc(xm, ym, sm, cm, &exo.r);
            let (vc, wc) = command(&e, &exo.r, &h.gains); // eq. 46
            vc_out = vc;
            wc_out = wc;
            let ev = vc - vm; // eq. 64
            let ew = wc - wm;
            dy[IEV] = ev;
            dy[IEW] = ew;
            let u = self.law.with(VelocityStage {
                e: &e,
                r: &exo.r,
                gains: &h.gains,
                pose_dot,
                error: [ev, ew],
                y,
                dy: &mut dy,
            });
            wheel_torques(u) // eq. 37
        } else {
            h.tau_agent
        };
        let limit = lp.limit;
        let saturated = tau_cmd[0].abs().ge(limit) | tau_cmd[1].abs().ge(limit);
        let (ua, tau) = actuate(tau_cmd, limit, &h.fault, exo.d);
        let acc = dynamics(&lp.plant, y[V], y[W], ua); // eq. 44
        dy[V] = acc[0];
        dy[W] = acc[1];
        let out = LoopOutputs {
            tau,
            vc: vc_out,
            wc: wc_out,
            saturated,
            tau_cmd: [
                Real::clamp(tau_cmd[0], -limit, limit),
                Real::clamp(tau_cmd[1], -limit, limit),
            ],
        };
        (dy, out)
    }
}

/// The velocity loop's part of [`LoopConstants::rhs`]: its input from the state and the
/// kinematic controller, its torques' u, its own states' derivatives into `dy`.
struct VelocityStage<'a, T: Real> {
    e: &'a TrackingError<T>,
    r: &'a RefPoint<T>,
    gains: &'a Gains<T>,
    pose_dot: [T; 3],
    /// (e_v, e_w), eq. 64.
    error: [T; 2],
    y: &'a [T; N],
    dy: &'a mut [T; N],
}

impl<T: Real> WithLoop for VelocityStage<'_, T> {
    type Out = [T; 2];

    #[inline(always)]
    fn run<L: VelocityLoop>(self, law: &L) -> [T; 2] {
        let y = self.y;
        let command_rate = if L::USES_COMMAND_RATE {
            let (vcd, wcd) = command_rate(self.e, self.r, self.gains, self.pose_dot);
            [vcd, wcd]
        } else {
            [T::splat(0.0); 2]
        };
        let [i, j] = own_states(L::STATES);
        let (u, d) = law.torques(&LoopInput {
            error: self.error,
            integral: [y[IEV], y[IEW]],
            own: [y[i], y[j]],
            command_rate,
        });
        self.dy[i] = d[0];
        self.dy[j] = d[1];
        u
    }
}

/// One physics step's right-hand side for [`crate::integrate::rk4`]: the loop with what
/// is held over the step, the exogenous signals at t, t + h/2 and t + h, and sin, cos θ
/// at t.
///
/// The signals at t + h/2 and t + h are evaluated after the first and the second stage:
/// they do not depend on the state, so the processor overlaps them with the stages'
/// dependency chains instead of running them up front.
pub(super) struct StepRhs<'a, T: Real> {
    pub(super) closed_loop: &'a LoopConstants,
    pub(super) lanes: &'a LoopLanes<T>,
    pub(super) exo_params: &'a ExogenousParams<T>,
    pub(super) inputs: StepInputs<T>,
    /// t + h/2 and t + h.
    pub(super) t_half: T,
    pub(super) t1: T,
    pub(super) exo: [Exogenous<T>; 3],
    /// The signals at t + h/2 and t + h when they were computed once for all lanes
    /// ([`super::exo_table::ExoTable`]): read instead of evaluated.
    pub(super) shared: Option<[Exogenous<T>; 2]>,
    /// sin θ, cos θ at t.
    pub(super) trig0: (T, T),
    /// Algebraic outputs of the first stage (those at t).
    pub(super) out0: LoopOutputs<T>,
}

impl<T: Real> integrate::Stages<T, N> for StepRhs<'_, T> {
    #[inline(always)]
    fn eval<const STAGE: usize>(&mut self, y: &[T; N]) -> [T; N] {
        let (exo, trig) = match STAGE {
            0 => (&self.exo[0], self.trig0),
            1 | 2 => (&self.exo[1], y[TH].sin_cos()),
            _ => (&self.exo[2], y[TH].sin_cos()),
        };
        let (dy, out) = self.closed_loop.rhs(self.lanes, exo, y, trig, &self.inputs);
        match STAGE {
            0 => {
                self.out0 = out;
                self.exo[1] = match &self.shared {
                    Some(s) => s[0],
                    None => self.exo_params.at(self.t_half),
                };
            }
            1 => {
                self.exo[2] = match &self.shared {
                    Some(s) => s[1],
                    None => self.exo_params.at(self.t1),
                }
            }
            _ => {}
        }
        dy
    }
}
