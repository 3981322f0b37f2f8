//! The info of one env step (docs/env.md "Info"), declared once: [`INFO_FIELDS`] names each
//! key, its width and how its numbers read, and [`write_info_row`] writes one row of
//! `f64` in that layout. The single env's info dict, the vector envs' batched info
//! arrays and SB3's per-env info dicts are all built from these rows and this schema
//! (`ddmr_env._core.INFO_SCHEMA`), so the layout is kept in this file only.

use crate::fault::FaultKind;
use crate::sim::{Sim, StepOut};

/// How a field's numbers read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InfoType {
    /// A float; a field of width > 1 is a tuple of them.
    Float,
    /// 0 or 1: a bool; a field of width > 1 is a tuple of them.
    Bool,
    /// A float, NaN meaning "none" (the onset of a scenario without a fault).
    OptionalFloat,
    /// An index into [`FAULT_KINDS`], NaN meaning no fault.
    FaultKind,
}

impl InfoType {
    /// The name `ddmr_env._core.INFO_SCHEMA` gives it.
    pub fn name(&self) -> &'static str {
        match self {
            InfoType::Float => "float",
            InfoType::Bool => "bool",
            InfoType::OptionalFloat => "optional_float",
            InfoType::FaultKind => "fault_kind",
        }
    }
}

/// One key of the info dict.
#[derive(Debug, Clone, Copy)]
pub struct InfoField {
    /// The nested dict it sits in (`fault`, `params`, `reward_terms`), or `None` at the
    /// top level.
    pub group: Option<&'static str>,
    pub name: &'static str,
    /// Columns of the row (a tuple of this length when > 1).
    pub width: usize,
    pub ty: InfoType,
}

impl InfoField {
    /// The key, dotted for a nested one (`fault.k_R`).
    pub fn key(&self) -> String {
        match self.group {
            Some(g) => format!("{g}.{}", self.name),
            None => self.name.to_string(),
        }
    }
}

const fn field(name: &'static str, width: usize, ty: InfoType) -> InfoField {
    InfoField {
        group: None,
        name,
        width,
        ty,
    }
}

const fn nested(group: &'static str, name: &'static str, ty: InfoType) -> InfoField {
    nested_wide(group, name, 1, ty)
}

const fn nested_wide(
    group: &'static str,
    name: &'static str,
    width: usize,
    ty: InfoType,
) -> InfoField {
    InfoField {
        group: Some(group),
        name,
        width,
        ty,
    }
}

use InfoType::{Bool, Float, OptionalFloat};

/// The info's keys, in the order of the dict and of the row's columns.
pub const INFO_FIELDS: [InfoField; 22] = [
    // Time [s] since the reset.
    field("t", 1, Float),
    // True pose (x, y, θ) [m, m, rad].
    field("pose", 3, Float),
    // Reference pose (x_r, y_r, θ_r).
    field("ref_pose", 3, Float),
    // True tracking error (x_e, y_e, θ_e) of eq. 45, robot frame.
    field("errors", 3, Float),
    // True (v, w) [m/s, rad/s].
    field("velocity", 2, Float),
    // Kinematic gains (Kx, Ky, Kθ) in use.
    field("gains", 3, Float),
    // Applied wheel torques (τ_R, τ_L) [N m] at the start of the last physics step.
    field("torques", 2, Float),
    // The episode's fault: kind, effectiveness factors, onset, whether it has struck.
    nested("fault", "kind", InfoType::FaultKind),
    nested("fault", "k_R", Float),
    nested("fault", "k_L", Float),
    nested("fault", "onset", OptionalFloat),
    nested("fault", "active", Bool),
    // The wheels (right, left) the fault touches once active (`Fault::wheels`).
    nested_wide("fault", "wheels", 2, Bool),
    // The robot's total mass m0 and inertia I0 under this scenario (eq. 44).
    nested("params", "m0", Float),
    nested("params", "I0", Float),
    // The last step's reward by term (they sum to the reward).
    nested("reward_terms", "position", Float),
    nested("reward_terms", "heading", Float),
    nested("reward_terms", "torque", Float),
    nested("reward_terms", "smoothness", Float),
    nested("reward_terms", "torque_rate", Float),
    nested("reward_terms", "divergence", Float),
    // The episode ended by divergence.
    field("diverged", 1, Bool),
];

/// The fault kinds in the order of a [`InfoType::FaultKind`] column's index: all of them,
/// as `fault.rs` declares them.
pub const FAULT_KINDS: &[FaultKind] = FaultKind::ALL;

const fn total_width() -> usize {
    let mut w = 0;
    let mut i = 0;
    while i < INFO_FIELDS.len() {
        w += INFO_FIELDS[i].width;
        i += 1;
    }
    w
}

/// Columns of one info row.
pub const INFO_WIDTH: usize = total_width();

/// Column names: the key for width 1, `key[k]` for the k-th of a tuple, the group
/// prefixed with a dot (`fault.k_R`).
pub fn column_names() -> Vec<String> {
    let mut out = Vec::with_capacity(INFO_WIDTH);
    for f in &INFO_FIELDS {
        let key = f.key();
        if f.width == 1 {
            out.push(key);
        } else {
            out.extend((0..f.width).map(|k| format!("{key}[{k}]")));
        }
    }
    out
}

/// Writes `sim`'s info after the step that returned `last` into `row` (length
/// [`INFO_WIDTH`]), in the layout of [`INFO_FIELDS`].
pub fn write_info_row(sim: &Sim, last: &StepOut, row: &mut [f64]) {
    let p = sim.pose();
    let r = sim.reference_point();
    let e = sim.errors();
    let v = sim.velocity();
    let k = sim.gains();
    let tau = sim.torques();
    let sc = sim.scenario();
    let flag = |b: bool| b as u8 as f64;
    let (kind, k_r, k_l, onset, wheels) = match &sc.fault {
        Some(f) => (f.kind.index() as f64, f.k_r, f.k_l, f.onset, f.wheels()),
        None => (f64::NAN, 1.0, 1.0, f64::NAN, [false, false]),
    };
    let t = &last.terms;
    let vals: [f64; INFO_WIDTH] = [
        sim.time(),
        p[0],
        p[1],
        p[2],
        r.x,
        r.y,
        r.theta,
        e[0],
        e[1],
        e[2],
        v[0],
        v[1],
        k.kx,
        k.ky,
        k.kth,
        tau[0],
        tau[1],
        kind,
        k_r,
        k_l,
        onset,
        flag(sim.fault_active()),
        flag(wheels[0]),
        flag(wheels[1]),
        sc.params.m0(),
        sc.params.i0(),
        t.position,
        t.heading,
        t.torque,
        t.smoothness,
        t.torque_rate,
        t.divergence,
        flag(sim.diverged()),
    ];
    row.copy_from_slice(&vals);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_schema_covers_the_row() {
        assert_eq!(column_names().len(), INFO_WIDTH);
        assert_eq!(INFO_WIDTH, 33);
        let names = column_names();
        assert_eq!(names[0], "t");
        assert_eq!(names[17], "fault.kind");
        assert_eq!(names[INFO_WIDTH - 1], "diverged");
    }

    #[test]
    fn fault_kinds_are_all_listed_once() {
        for (i, k) in FAULT_KINDS.iter().enumerate() {
            assert_eq!(FAULT_KINDS.iter().position(|x| x == k), Some(i));
            assert_eq!(k.index(), i);
        }
    }
}
