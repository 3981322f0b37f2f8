//! Robot parameters (paper Table 1) and the quantities derived from them
//! (eq. 26, 27, 44).

use serde::{Deserialize, Serialize};

use crate::error::{require_positive, DdmrError, Result};

/// Physical parameters of the differential-drive robot. Field names in JSON are the
/// paper's symbols (`mc`, `mw`, `R`, `L`, `d`, `Ic`, `Im`, `Iw`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotParams {
    /// Body mass without the driven wheels m_c \[kg\] (Table 1: 17).
    pub mc: f64,
    /// Mass of one driven wheel with its actuator m_w \[kg\] (Table 1: 0.5).
    pub mw: f64,
    /// Wheel radius R \[m\] (Table 1: 0.095).
    #[serde(rename = "R")]
    pub r: f64,
    /// Half the distance between the wheels L \[m\] (Table 1: 0.24).
    #[serde(rename = "L")]
    pub l: f64,
    /// Distance from the axle midpoint A to the centre of mass C, d \[m\] (Table 1: 0.05).
    /// May be zero or negative (C behind A).
    pub d: f64,
    /// Body moment of inertia about the vertical axis through C, I_c [kg m²] (Table 1: 0.537).
    #[serde(rename = "Ic")]
    pub ic: f64,
    /// Wheel+actuator inertia about a wheel diameter I_m [kg m²] (Table 1: 0.0011).
    #[serde(rename = "Im")]
    pub im: f64,
    /// Wheel+actuator inertia about the wheel axle I_w [kg m²] (Table 1: 0.0023).
    #[serde(rename = "Iw")]
    pub iw: f64,
}

impl Default for RobotParams {
    fn default() -> Self {
        RobotParams {
            mc: 17.0,
            mw: 0.5,
            r: 0.095,
            l: 0.24,
            d: 0.05,
            ic: 0.537,
            im: 0.0011,
            iw: 0.0023,
        }
    }
}

impl RobotParams {
    /// Checks every field; the error names the first bad one.
    pub fn validate(&self) -> Result<()> {
        require_positive("params.mc", self.mc)?;
        require_positive("params.mw", self.mw)?;
        require_positive("params.R", self.r)?;
        require_positive("params.L", self.l)?;
        if !self.d.is_finite() {
            return Err(DdmrError::config("params.d", self.d, "must be finite"));
        }
        require_positive("params.Ic", self.ic)?;
        require_positive("params.Im", self.im)?;
        require_positive("params.Iw", self.iw)?;
        Ok(())
    }

    /// Total mass m = m_c + 2 m_w (eq. 26).
    pub fn m(&self) -> f64 {
        self.mc + 2.0 * self.mw
    }

    /// Equivalent inertia about A, I = I_c + m_c d² + 2 m_w L² + 2 I_m (eq. 27).
    pub fn inertia(&self) -> f64 {
        self.ic + self.mc * self.d * self.d + 2.0 * self.mw * self.l * self.l + 2.0 * self.im
    }

    /// Reflected mass m0 = m + 2 I_w / R² (eq. 44).
    pub fn m0(&self) -> f64 {
        self.m() + 2.0 * self.iw / (self.r * self.r)
    }

    /// Reflected inertia I0 = I + 2 L² I_w / R² (eq. 44).
    pub fn i0(&self) -> f64 {
        self.inertia() + 2.0 * self.l * self.l * self.iw / (self.r * self.r)
    }

    /// The same robot with m_c and I_c changed so that m0 and I0 take the given values
    /// (a payload change: what the `random` scenario draws). Fails if that would need a
    /// non-positive body mass or inertia.
    pub fn with_m0_i0(&self, m0: f64, i0: f64) -> Result<RobotParams> {
        let mut p = *self;
        p.mc = m0 - 2.0 * p.mw - 2.0 * p.iw / (p.r * p.r);
        if !(p.mc > 0.0) {
            return Err(DdmrError::config(
                "m0",
                m0,
                "too small for the wheels' own mass",
            ));
        }
        let rest = p.mc * p.d * p.d
            + 2.0 * p.mw * p.l * p.l
            + 2.0 * p.im
            + 2.0 * p.l * p.l * p.iw / (p.r * p.r);
        p.ic = i0 - rest;
        if !(p.ic > 0.0) {
            return Err(DdmrError::config(
                "I0",
                i0,
                "too small for the wheels' own inertia",
            ));
        }
        Ok(p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derived_quantities_match_model_md() {
        let p = RobotParams::default();
        assert!((p.m0() - 18.5097).abs() < 1e-4, "m0 = {}", p.m0());
        assert!((p.i0() - 0.66866).abs() < 1e-5, "I0 = {}", p.i0());
    }

    #[test]
    fn payload_change_hits_requested_m0_i0() {
        let p = RobotParams::default().with_m0_i0(30.0, 2.0).unwrap();
        assert!((p.m0() - 30.0).abs() < 1e-12);
        assert!((p.i0() - 2.0).abs() < 1e-12);
    }
}
