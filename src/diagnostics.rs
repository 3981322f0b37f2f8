//! What lets an agent notice a fault it cannot observe directly (docs/env.md
//! "Observations"): per control step a *diagnostic frame* of measured quantities, kept
//! for the last `obs_history` steps, and the optional privileged fault channel.
//!
//! Everything in a frame is what a real robot measures or knows: its tracking and
//! velocity errors, the torques it *commanded* (after the limit, before any actuator
//! fault: a motor driver knows its current set-point, not the torque it produced), and
//! the odometry residuals: how far the measured pose moved over the period against what
//! the measured body velocities say it should have moved. A kinematic loss of
//! effectiveness k shows up there as −(1 − k) v; a torque fault as commanded torque
//! that does not accelerate the robot.

use serde::{Deserialize, Serialize};

/// Names of one diagnostic frame's entries (suffixed `_t-k` in the observation).
pub const FRAME_NAMES: [&str; FRAME_LEN] = [
    "x_e",
    "y_e",
    "sin_theta_e",
    "e_v",
    "e_w",
    "tau_cmd_R",
    "tau_cmd_L",
    "odom_residual_v",
    "odom_residual_w",
];
pub const FRAME_LEN: usize = 9;
/// Longest history the observation may carry.
pub const MAX_HISTORY: usize = 16;
/// Names of the privileged fault channel (`observe_fault`).
pub const FAULT_NAMES: [&str; 3] = ["fault_k_R", "fault_k_L", "fault_active"];

/// One control step's diagnostic frame, already scaled: m, m/s, rad/s ÷ 2, torque ÷
/// max_torque.
pub type Frame = [f64; FRAME_LEN];

/// Sums over one control period, for the frame at its end.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct PeriodAcc {
    /// Measured pose (x, y, θ) at the start of the period.
    pub pose0: [f64; 3],
    /// Σ commanded (limited) wheel torques over the physics steps.
    pub tau_cmd: [f64; 2],
    /// Σ measured v and w over the physics steps.
    pub vel: [f64; 2],
    pub steps: u32,
}

impl PeriodAcc {
    pub fn start(pose: [f64; 3]) -> Self {
        PeriodAcc {
            pose0: pose,
            ..Default::default()
        }
    }

    #[inline]
    pub fn add(&mut self, tau_cmd: [f64; 2], v: f64, w: f64) {
        self.tau_cmd[0] += tau_cmd[0];
        self.tau_cmd[1] += tau_cmd[1];
        self.vel[0] += v;
        self.vel[1] += w;
        self.steps += 1;
    }

    /// Mean commanded torques ÷ `max_torque` and the odometry residuals
    /// (Δs/T − v̄, Δθ/T − w̄) of the period of length `period` \[s\] ending at `pose`,
    /// Δs measured along the period's mean heading.
    pub fn finish(&self, pose: [f64; 3], period: f64, max_torque: f64) -> [f64; 4] {
        if self.steps == 0 {
            return [0.0; 4];
        }
        let n = self.steps as f64;
        let dth = pose[2] - self.pose0[2];
        // Along the mean heading: the chord of a circular arc points that way.
        let (s, c) = (self.pose0[2] + 0.5 * dth).sin_cos();
        let ds = c * (pose[0] - self.pose0[0]) + s * (pose[1] - self.pose0[1]);
        [
            self.tau_cmd[0] / n / max_torque,
            self.tau_cmd[1] / n / max_torque,
            ds / period - self.vel[0] / n,
            (dth / period - self.vel[1] / n) / 2.0,
        ]
    }
}

/// The last `len` frames, newest first when read.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct History {
    frames: Vec<Frame>,
    head: usize,
}

impl History {
    /// `len` copies of `frame` (the start of an episode: no past yet).
    pub fn filled(len: usize, frame: Frame) -> Self {
        History {
            frames: vec![frame; len],
            head: 0,
        }
    }

    pub fn len(&self) -> usize {
        self.frames.len()
    }

    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    pub fn push(&mut self, frame: Frame) {
        if self.frames.is_empty() {
            return;
        }
        self.head = (self.head + 1) % self.frames.len();
        self.frames[self.head] = frame;
    }

    /// Frame k steps ago (0 = newest).
    pub fn ago(&self, k: usize) -> &Frame {
        let n = self.frames.len();
        &self.frames[(self.head + n - k % n) % n]
    }
}

/// Observation names of the history part: `x_e_t-0`, …, `odom_residual_w_t-{len-1}`.
pub fn history_names(len: usize) -> Vec<String> {
    (0..len)
        .flat_map(|k| FRAME_NAMES.iter().map(move |n| format!("{n}_t-{k}")))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn history_reads_newest_first_and_wraps() {
        let f = |x: f64| [x; FRAME_LEN];
        let mut h = History::filled(3, f(0.0));
        for x in 1..=5 {
            h.push(f(x as f64));
        }
        assert_eq!(h.ago(0)[0], 5.0);
        assert_eq!(h.ago(1)[0], 4.0);
        assert_eq!(h.ago(2)[0], 3.0);
    }

    #[test]
    fn odometry_residual_of_a_slowed_robot_is_minus_the_lost_speed() {
        // Measured v = 1 m/s but the pose advanced only 0.5 m in 1 s along θ = 0.3.
        let mut a = PeriodAcc::start([0.0, 0.0, 0.3]);
        for _ in 0..10 {
            a.add([2.0, -1.0], 1.0, 0.0);
        }
        let f = a.finish([0.5 * 0.3f64.cos(), 0.5 * 0.3f64.sin(), 0.3], 1.0, 10.0);
        assert!((f[0] - 0.2).abs() < 1e-15 && (f[1] + 0.1).abs() < 1e-15);
        assert!((f[2] + 0.5).abs() < 1e-12, "{}", f[2]);
        assert!(f[3].abs() < 1e-15);
    }
}
