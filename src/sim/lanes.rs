//! A control period's physics steps for one robot (`T = f64`, [`super::Sim::step`]) or
//! for robots in SIMD lanes (`T = F64x4`, [`crate::batch::Batch`]): the same code, so the
//! vector env equals N single envs bit for bit.
//!
//! The lanes are gathered from the robots' [`Run`]s at the start of the period, stepped
//! together (the loop of `closed_loop`, RK4, the sensors' filter, the torque and reward
//! sums), and scattered back at its end. What is random or rare runs one lane at a
//! time on the lane's own [`Run`]: the sensor noise draws (each robot's own stream), the
//! NN tuner's updates, the 10 ms metric samples and the diagnostic period. A robot that
//! diverges (or whose state goes non-finite) leaves the lanes at once: its values are
//! scattered back then, and its lane is computed on but never read again.

use super::closed_loop::{
    Exogenous, ExogenousParams, LoopLanes, LoopOutputs, StepInputs, StepRhs, ALP, GAM, N, TH, V, W,
    X, Y,
};
use super::config::Periods;
use super::exo_table::ExoTable;
use super::reward::{RewardAcc, RewardSums};
use super::sensors::SensorModel;
use super::{Episode, GainSource, Run, SimConfig};
use crate::control::kinematic::{command, tracking_error, wrap_angle, Gains};
use crate::control::nn_tuner::Sample;
use crate::elementary::Elementary;
use crate::fault::FaultEffect;
use crate::integrate::rk4;
use crate::metrics::TorqueSums;
use crate::simd::{Lanewise, Mask, Real, MAX_LANES};

/// One robot of a period: its episode and its run.
pub(super) struct Lane<'a> {
    pub(super) ep: &'a Episode,
    pub(super) run: &'a mut Run,
}

/// How one robot's period ended.
#[derive(Debug, Clone, Copy)]
pub(super) struct LaneEnd {
    pub(super) sums: RewardSums,
    pub(super) diverged: bool,
}

/// What steps, per lane, during a period.
struct Stepped<T: Real> {
    state: [T; N],
    exo_now: Exogenous<T>,
    trig: (T, T),
    outputs: LoopOutputs<T>,
    gains: Gains<T>,
    tau_agent: [T; 2],
    meas_err: [T; 5],
    filtered: [T; 5],
    torque: TorqueSums<T>,
    fault_active: T::Mask,
    sums: RewardSums<T>,
}

/// The episodes' constants, per lane.
struct EpisodeLanes<T: Real> {
    lp: LoopLanes<T>,
    exo: ExogenousParams<T>,
    /// The fault's effect once active (healthy without a fault) and its onset (+∞).
    fault: FaultEffect<T>,
    onset: T,
    sensors: SensorModel<T>,
}

impl<T: Real> EpisodeLanes<T> {
    fn gather(lanes: &[Lane<'_>]) -> EpisodeLanes<T> {
        let ep = |i: usize| lanes[i].ep;
        EpisodeLanes {
            lp: LoopLanes::gather(|i| ep(i).closed_loop.lanes()),
            exo: ExogenousParams::gather(|i| ep(i).exo_params),
            fault: FaultEffect::gather(|i| FaultEffect::of(ep(i).scenario.fault.as_ref(), true)),
            onset: T::from_fn(|i| ep(i).onset().unwrap_or(f64::INFINITY)),
            sensors: SensorModel::gather(|i| ep(i).sensor_model()),
        }
    }
}

impl<T: Real> Stepped<T> {
    fn gather(lanes: &[Lane<'_>]) -> Stepped<T> {
        let run = |i: usize| &*lanes[i].run;
        Stepped {
            state: Lanewise::gather(|i| run(i).state),
            exo_now: Exogenous::gather(|i| run(i).exo_now),
            trig: (T::from_fn(|i| run(i).trig.0), T::from_fn(|i| run(i).trig.1)),
            outputs: LoopOutputs::gather(|i| run(i).outputs),
            gains: Gains::gather(|i| run(i).gains),
            tau_agent: Lanewise::gather(|i| run(i).tau_agent),
            meas_err: Lanewise::gather(|i| run(i).sensors.error),
            filtered: Lanewise::gather(|i| run(i).sensors.filtered()),
            torque: TorqueSums::gather(|i| run(i).metrics.torque),
            fault_active: Lanewise::gather(|i| run(i).fault_active),
            sums: RewardSums::zero(),
        }
    }

    /// Writes lane `i` back into `run` and says how its period ended.
    fn scatter(&self, i: usize, run: &mut Run, diverged: bool) -> LaneEnd {
        run.state = self.state.lane(i);
        run.exo_now = self.exo_now.lane(i);
        run.trig = (self.trig.0.lane(i), self.trig.1.lane(i));
        run.outputs = self.outputs.lane(i);
        run.gains = self.gains.lane(i);
        run.sensors
            .set(self.meas_err.lane(i), self.filtered.lane(i));
        run.metrics.torque = self.torque.lane(i);
        run.fault_active = self.fault_active.lane(i);
        if diverged {
            run.diverged = true;
        }
        LaneEnd {
            sums: self.sums.lane(i),
            diverged,
        }
    }

    /// The NN tuner's updates (eq. 47-63) of the active lanes due at this physics step,
    /// one lane at a time on its own tuner.
    fn nn_updates(
        &mut self,
        cfg: &SimConfig,
        periods: &Periods,
        k_start: &Gains,
        lanes: &mut [Lane<'_>],
        active: &[bool; MAX_LANES],
        steps: &[u64; MAX_LANES],
    ) {
        let mut changed = false;
        let mut g = [Gains::PAPER; MAX_LANES];
        for i in 0..T::LANES {
            g[i] = self.gains.lane(i);
            if !active[i] || !steps[i].is_multiple_of(periods.per_nn as u64) {
                continue;
            }
            let pose = self.measured_pose(i);
            let r = self.exo_now.r.lane(i);
            let e = tracking_error(pose[0], pose[1], pose[2], &r);
            let (vc, wc) = command(&e, &r, &g[i]);
            let sample = Sample {
                command: [vc, wc],
                pose,
                error: &e,
                v_r: r.v,
            };
            let tuner = lanes[i].run.nn_tuner.as_mut().expect("nn tuner");
            g[i] = tuner.update(&cfg.nn_tuner, &g[i], k_start, &sample);
            changed = true;
        }
        if changed {
            self.gains = Gains::gather(|i| g[i]);
        }
    }

    /// The 10 ms metric samples (docs/model.md §11) of the active lanes due now: those
    /// whose step count is a multiple of the metric period (`phase[i] == 0`).
    #[inline(always)]
    fn sample_metrics(
        &self,
        cfg: &SimConfig,
        lanes: &mut [Lane<'_>],
        active: &[bool; MAX_LANES],
        steps: &[u64; MAX_LANES],
        phase: &[u64; MAX_LANES],
    ) {
        for i in 0..T::LANES {
            if active[i] && phase[i] == 0 {
                let r = self.exo_now.r.lane(i);
                let ex = r.x - self.state[X].lane(i);
                let ey = r.y - self.state[Y].lane(i);
                let theta_e =
                    wrap_angle(self.exo_now.heading.theta_lane(i) - self.state[TH].lane(i));
                let t = steps[i] as f64 * cfg.physics_dt;
                let onset = lanes[i].ep.onset();
                lanes[i]
                    .run
                    .metrics
                    .sample(t, ex, ey, theta_e, onset, cfg.recovery_band);
            }
        }
    }

    /// The diagnostic period's sums (the observation history) of the active lanes.
    #[inline(always)]
    fn record_history(&self, lanes: &mut [Lane<'_>], active: &[bool; MAX_LANES]) {
        for i in 0..T::LANES {
            if active[i] {
                let vm = self.state[V].lane(i) + self.meas_err[3].lane(i);
                let wm = self.state[W].lane(i) + self.meas_err[4].lane(i);
                let tau_cmd = [
                    self.outputs.tau_cmd[0].lane(i),
                    self.outputs.tau_cmd[1].lane(i),
                ];
                lanes[i].run.period.add(tau_cmd, vm, wm);
            }
        }
    }

    /// Lane `i`'s measured pose (x, y, θ).
    fn measured_pose(&self, i: usize) -> [f64; 3] {
        [
            self.state[X].lane(i) + self.meas_err[0].lane(i),
            self.state[Y].lane(i) + self.meas_err[1].lane(i),
            self.state[TH].lane(i) + self.meas_err[2].lane(i),
        ]
    }
}

/// One control period's physics steps (`periods.per_control` of them, fewer for a
/// robot that diverges) for the robots of `lanes`, `T::LANES` of them, all under
/// `cfg`. Returns each robot's reward sums and whether it diverged.
///
/// With a `table`, lanes whose exogenous signals are the same (bitwise-equal parameters,
/// the same first physics step) read them from it, computed once per period for every
/// group that shares them; the numbers are the same without it.
#[inline(always)]
pub(super) fn control_period<T: Real>(
    cfg: &SimConfig,
    periods: &Periods,
    k_start: &Gains,
    lanes: &mut [Lane<'_>],
    table: Option<&mut ExoTable>,
) -> [Option<LaneEnd>; MAX_LANES] {
    debug_assert_eq!(lanes.len(), T::LANES);
    let dt = cfg.physics_dt;
    let episode = EpisodeLanes::<T>::gather(lanes);
    let mut stepped = Stepped::<T>::gather(lanes);
    let mut ends: [Option<LaneEnd>; MAX_LANES] = [None; MAX_LANES];
    let mut steps = [0u64; MAX_LANES];
    for (i, l) in lanes.iter().enumerate() {
        steps[i] = l.run.physics_steps;
    }
    // Uniform over a batch: one configuration.
    let ep0: &Episode = lanes[0].ep;
    let closed_loop = &ep0.closed_loop;
    let nn = cfg.gain_source == GainSource::NnTuner && lanes[0].run.nn_tuner.is_some();
    let history = !lanes[0].run.history.is_empty();
    let noisy = episode.sensors.any_noisy();
    let inv_tau2 = RewardAcc::inv_tau2(&cfg.reward);
    let bound2 = T::splat(cfg.divergence_bound * cfg.divergence_bound);
    let (gam_lo, gam_hi) = (
        T::splat(closed_loop.bounds.gamma[0]),
        T::splat(closed_loop.bounds.gamma[1]),
    );
    let (alp_lo, alp_hi) = (
        T::splat(closed_loop.bounds.alpha[0]),
        T::splat(closed_loop.bounds.alpha[1]),
    );
    let shared = shared_signals::<T>(lanes, &steps, periods.per_control, dt, table);
    let mut active = [true; MAX_LANES];
    let mut live = T::LANES;
    // steps[i] mod the metric period, kept by increments: one integer division per lane
    // and period instead of one per physics step.
    let per_metric = periods.per_metric as u64;
    let mut metric_phase = [0u64; MAX_LANES];
    for i in 0..T::LANES {
        metric_phase[i] = steps[i] % per_metric;
    }
    // Each step's end time is the next step's start: steps[i] as f64 * dt, converted once.
    let mut t0 = T::from_fn(|i| steps[i] as f64 * dt);
    for j in 0..periods.per_control {
        let t1 = T::from_fn(|i| (steps[i] + 1) as f64 * dt);
        stepped.fault_active = t0.ge(episode.onset);
        if nn {
            stepped.nn_updates(cfg, periods, k_start, lanes, &active, &steps);
        }
        let fault = episode.fault.held(stepped.fault_active);
        let mut stages = StepRhs {
            closed_loop,
            lanes: &episode.lp,
            exo_params: &episode.exo,
            inputs: StepInputs::new(stepped.gains, fault, stepped.tau_agent, stepped.meas_err),
            t_half: t0 + T::splat(0.5 * dt),
            t1,
            exo: [stepped.exo_now; 3],
            shared: shared.map(|(half, end)| {
                [
                    Exogenous::gather(|_| half[j]),
                    Exogenous::gather(|_| end[j]),
                ]
            }),
            trig0: stepped.trig,
            out0: stepped.outputs,
        };
        let y1 = rk4(&mut stages, &stepped.state, dt);
        let mut finite = y1[0].is_finite();
        for v in &y1[1..] {
            finite = finite & v.is_finite();
        }
        if !finite.all() {
            // The step is discarded for those robots: state, outputs and metrics stay
            // at the last finite step.
            for i in 0..T::LANES {
                if active[i] && !finite.bit(i) {
                    ends[i] = Some(stepped.scatter(i, lanes[i].run, true));
                    active[i] = false;
                    live -= 1;
                }
            }
            if live == 0 {
                break;
            }
        }
        let out0 = stages.out0;
        let e1 = stages.exo[2];
        stepped.outputs = out0;
        let torque_variation = stepped.torque.add(out0.tau, dt, out0.saturated);
        stepped.state = y1;
        // Keep the estimates inside their projection bounds (docs/model.md §6).
        stepped.state[GAM] = stepped.state[GAM].clamp(gam_lo, gam_hi);
        stepped.state[ALP] = stepped.state[ALP].clamp(alp_lo, alp_hi);
        for i in 0..T::LANES {
            steps[i] += 1;
            metric_phase[i] = if metric_phase[i] + 1 == per_metric {
                0
            } else {
                metric_phase[i] + 1
            };
        }
        t0 = t1;
        stepped.exo_now = e1;
        stepped.trig = stepped.state[TH].sin_cos();
        // The sensors: each robot's noise from its own stream.
        let noise = if noisy {
            draw_noise::<T>(&episode.sensors, lanes, &active)
        } else {
            [T::splat(0.0); 5]
        };
        stepped.meas_err =
            episode
                .sensors
                .measure(&noise, &stepped.state, &mut stepped.filtered, false);
        stepped.sample_metrics(cfg, lanes, &active, &steps, &metric_phase);
        if history {
            stepped.record_history(lanes, &active);
        }
        let pos2 = stepped.sums.add(
            &stepped.exo_now.r,
            &stepped.state,
            stepped.trig,
            stepped.outputs.tau,
            torque_variation,
            inv_tau2,
        );
        let out = pos2.gt(bound2);
        if out.any() {
            for i in 0..T::LANES {
                if active[i] && out.bit(i) {
                    ends[i] = Some(stepped.scatter(i, lanes[i].run, true));
                    active[i] = false;
                    live -= 1;
                }
            }
            if live == 0 {
                break;
            }
        }
    }
    for i in 0..T::LANES {
        if active[i] {
            ends[i] = Some(stepped.scatter(i, lanes[i].run, false));
        }
    }
    for (l, end) in lanes.iter_mut().zip(ends) {
        // Steps taken: the robots that left early stopped counting then.
        l.run.physics_steps += end.map_or(0.0, |e| e.sums.steps()) as u64;
    }
    ends
}

/// One noise sample per noisy active lane, each from its robot's own stream (zero in
/// the other lanes).
fn draw_noise<T: Real>(
    sensors: &SensorModel<T>,
    lanes: &mut [Lane<'_>],
    active: &[bool; MAX_LANES],
) -> [T; 5] {
    let mut n = [[0.0; 5]; MAX_LANES];
    for i in 0..T::LANES {
        if active[i] && sensors.noisy(i) {
            let ep = lanes[i].ep;
            n[i] = lanes[i].run.sensors.draw(ep.scenario.sensor_noise.as_ref());
        }
    }
    std::array::from_fn(|k| T::from_fn(|i| n[i][k]))
}

/// The table's signals for this period when every lane shares them (bitwise-equal
/// parameters, the same first physics step) and there is more than one lane.
fn shared_signals<'t, T: Real>(
    lanes: &[Lane<'_>],
    steps: &[u64; MAX_LANES],
    per_control: usize,
    dt: f64,
    table: Option<&'t mut ExoTable>,
) -> Option<(&'t [Exogenous], &'t [Exogenous])> {
    let tb = table.filter(|_| T::LANES > 1)?;
    let params = &lanes[0].ep.exo_params;
    let key = params.key()?;
    let same = lanes
        .iter()
        .all(|l| l.ep.exo_params.key() == Some(key) && l.run.physics_steps == steps[0]);
    if same {
        tb.signals(params, steps[0], per_control, dt)
    } else {
        None
    }
}

/// [`control_period`] for four robots in one [`F64x4`](crate::simd::F64x4), compiled for
/// the CPU's best vector extension and chosen at run time (the abi3 wheel stays portable):
/// AVX2 and AVX on x86-64, the baseline SSE2 otherwise. The numbers are the same whichever
/// runs: no fused multiply-add is formed.
#[multiversion::multiversion(targets("x86_64+avx2+fma", "x86_64+avx"))]
pub(super) fn control_period_x4(
    cfg: &SimConfig,
    periods: &Periods,
    k_start: &Gains,
    lanes: &mut [Lane<'_>; 4],
    table: Option<&mut ExoTable>,
) -> [Option<LaneEnd>; MAX_LANES] {
    control_period::<crate::simd::F64x4>(cfg, periods, k_start, lanes, table)
}

/// [`control_period`] for one robot (`T = f64`, [`super::Sim::step`]), compiled for the
/// same targets as [`control_period_x4`] and chosen at run time: the scalar code gains the
/// three-operand VEX encodings (fewer register copies). The same numbers whichever runs.
#[multiversion::multiversion(targets("x86_64+avx2+fma", "x86_64+avx"))]
pub(super) fn control_period_x1(
    cfg: &SimConfig,
    periods: &Periods,
    k_start: &Gains,
    lane: &mut [Lane<'_>; 1],
) -> [Option<LaneEnd>; MAX_LANES] {
    control_period::<f64>(cfg, periods, k_start, lane, None)
}

/// The clone of the batch kernel (`control_period_x4`) the run-time dispatch picks on
/// this CPU: the same targets, so the same choice ("x86_64+avx2+fma", "x86_64+avx" or
/// "baseline").
#[multiversion::multiversion(targets("x86_64+avx2+fma", "x86_64+avx"))]
pub fn kernel_target() -> &'static str {
    multiversion::target::match_target! {
        "x86_64+avx2+fma" => "x86_64+avx2+fma",
        "x86_64+avx" => "x86_64+avx",
        _ => "baseline",
    }
}
