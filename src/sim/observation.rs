//! The agent's observation (docs/env.md "Observations"): its layout, scales and clipping,
//! the diagnostic frames of `obs_history`, and the privileged fault channel.

use super::config::ActionMode;
use super::Sim;
use crate::control::kinematic::{command, tracking_error, Gains, TrackingError};
use crate::diagnostics::{history_names, Frame, FAULT_NAMES, FRAME_LEN};
use crate::fault::Fault;

/// Observation layout in gains mode (docs/env.md "Observations").
pub const OBS_NAMES_GAINS: [&str; 20] = [
    "x_e",
    "y_e",
    "sin_theta_e",
    "cos_theta_e",
    "v",
    "w",
    "v_r",
    "w_r",
    "e_v",
    "e_w",
    "gain_x",
    "gain_y",
    "gain_theta",
    "preview_x_0.25s",
    "preview_y_0.25s",
    "preview_x_0.5s",
    "preview_y_0.5s",
    "preview_x_1s",
    "preview_y_1s",
    "time_fraction",
];
/// Observation layout in torques mode.
pub const OBS_NAMES_TORQUES: [&str; 19] = [
    "x_e",
    "y_e",
    "sin_theta_e",
    "cos_theta_e",
    "v",
    "w",
    "v_r",
    "w_r",
    "e_v",
    "e_w",
    "tau_cmd_R",
    "tau_cmd_L",
    "preview_x_0.25s",
    "preview_y_0.25s",
    "preview_x_0.5s",
    "preview_y_0.5s",
    "preview_x_1s",
    "preview_y_1s",
    "time_fraction",
];
/// Reference preview horizons \[s\].
pub const PREVIEW: [f64; 3] = [0.25, 0.5, 1.0];
/// Observations are clipped into ±OBS_CLIP.
pub const OBS_CLIP: f32 = 10.0;
/// Scales: positions [m], speeds [m/s], angular speeds [rad/s], preview [m].
const POS_SCALE: f64 = 1.0;
const V_SCALE: f64 = 1.0;
const W_SCALE: f64 = 2.0;
const PREVIEW_SCALE: f64 = 2.0;

impl Sim {
    /// Length of the base observation (before the history and the fault channel).
    pub(super) fn base_dim(&self) -> usize {
        match self.cfg.action_mode {
            ActionMode::Gains => OBS_NAMES_GAINS.len(),
            ActionMode::Torques => OBS_NAMES_TORQUES.len(),
        }
    }

    pub fn observation_dim(&self) -> usize {
        self.base_dim()
            + self.cfg.obs_history * FRAME_LEN
            + if self.cfg.observe_fault {
                FAULT_NAMES.len()
            } else {
                0
            }
    }

    pub fn observation_names(&self) -> Vec<String> {
        let base: &[&str] = match self.cfg.action_mode {
            ActionMode::Gains => &OBS_NAMES_GAINS,
            ActionMode::Torques => &OBS_NAMES_TORQUES,
        };
        let mut names: Vec<String> = base.iter().map(|s| s.to_string()).collect();
        names.extend(history_names(self.cfg.obs_history));
        if self.cfg.observe_fault {
            names.extend(FAULT_NAMES.iter().map(|s| s.to_string()));
        }
        names
    }

    /// Measured pose (x, y, θ): the truth plus the held measurement error.
    pub(super) fn measured_pose(&self) -> [f64; 3] {
        self.run.sensors.pose(&self.run.state)
    }

    /// Measured tracking error and pose (what the controllers see).
    #[inline]
    fn measured_error(&self) -> (TrackingError, [f64; 3]) {
        let pose = self.measured_pose();
        (
            tracking_error(pose[0], pose[1], pose[2], &self.run.exo_now.r),
            pose,
        )
    }

    /// The gains the observation's commands use: the loop's, or K0 when the agent's
    /// torques close the loop.
    fn observed_gains(&self) -> Gains {
        if self.cfg.classical() {
            self.run.gains
        } else {
            self.k0
        }
    }

    /// The diagnostic frame now, closing the current period at the measured `pose`.
    pub(super) fn frame(&self, pose: [f64; 3]) -> Frame {
        let run = &self.run;
        let e = tracking_error(pose[0], pose[1], pose[2], &run.exo_now.r);
        let (vm, wm) = run.sensors.velocity(&run.state);
        let (vc, wc) = command(&e, &run.exo_now.r, &self.observed_gains());
        let p = run
            .period
            .finish(pose, self.cfg.control_period, self.cfg.max_torque);
        let mut f = [0.0; FRAME_LEN];
        f[0] = e.xe / POS_SCALE;
        f[1] = e.ye / POS_SCALE;
        f[2] = e.sin_the;
        f[3] = (vc - vm) / V_SCALE;
        f[4] = (wc - wm) / W_SCALE;
        if run.period.steps == 0 {
            // The episode's first frame: the torques of t = 0, no motion yet.
            f[5] = run.outputs.tau_cmd[0] / self.cfg.max_torque;
            f[6] = run.outputs.tau_cmd[1] / self.cfg.max_torque;
        } else {
            f[5..9].copy_from_slice(&p);
        }
        f
    }

    /// Writes the observation (layout [`OBS_NAMES_GAINS`] / [`OBS_NAMES_TORQUES`]) into
    /// `out`, which must have length [`Sim::observation_dim`].
    pub fn observe(&self, out: &mut [f32]) {
        let run = &self.run;
        let (e, pose) = self.measured_error();
        let r = &run.exo_now.r;
        let (vm, wm) = run.sensors.velocity(&run.state);
        let (vc, wc) = command(&e, r, &self.observed_gains());
        let mut o = [0.0f64; 20];
        o[0] = e.xe / POS_SCALE;
        o[1] = e.ye / POS_SCALE;
        o[2] = e.sin_the;
        o[3] = e.cos_the;
        o[4] = vm / V_SCALE;
        o[5] = wm / W_SCALE;
        o[6] = r.v / V_SCALE;
        o[7] = r.w / W_SCALE;
        o[8] = (vc - vm) / V_SCALE;
        o[9] = (wc - wm) / W_SCALE;
        let mut j;
        match self.cfg.action_mode {
            ActionMode::Gains => {
                let a = run.gains.to_action(&self.k0);
                o[10..13].copy_from_slice(&a);
                j = 13;
            }
            ActionMode::Torques => {
                // Commanded (after the limit), never the applied torques: those would
                // reveal a torque fault the robot cannot measure.
                o[10] = run.outputs.tau_cmd[0] / self.cfg.max_torque;
                o[11] = run.outputs.tau_cmd[1] / self.cfg.max_torque;
                j = 12;
            }
        }
        let t = self.time();
        let scenario = self.scenario();
        for tau in PREVIEW {
            // Only the position is needed: θ_r stays deferred.
            let p = scenario.reference.eval_deferred(t + tau).0;
            let dx = p.x - pose[0];
            let dy = p.y - pose[1];
            o[j] = (e.c * dx + e.s * dy) / PREVIEW_SCALE;
            o[j + 1] = (-e.s * dx + e.c * dy) / PREVIEW_SCALE;
            j += 2;
        }
        o[j] = t / self.cfg.episode_seconds;
        j += 1;
        debug_assert_eq!(j, self.base_dim());
        debug_assert_eq!(out.len(), self.observation_dim());
        let mut k = j;
        for h in 0..run.history.len() {
            for v in run.history.ago(h) {
                out[k] = (*v as f32).clamp(-OBS_CLIP, OBS_CLIP);
                k += 1;
            }
        }
        if self.cfg.observe_fault {
            let [kr, kl] = scenario
                .fault
                .as_ref()
                .map_or([1.0, 1.0], Fault::effectiveness);
            out[k] = kr as f32;
            out[k + 1] = kl as f32;
            out[k + 2] = run.fault_active as u8 as f32;
        }
        for i in 0..j {
            out[i] = (o[i] as f32).clamp(-OBS_CLIP, OBS_CLIP);
        }
    }
}
