//! Scenarios (docs/env.md "Scenarios"): everything about one episode's world, as serde
//! JSON, with the presets `paper` and `nominal` and the seeded `random` and `ood`
//! samplers.

use std::f64::consts::{FRAC_PI_4, PI};

use rand::Rng;
use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::control::asmc::AsmcConfig;
use crate::disturbance::{Disturbance, SensorNoise};
use crate::error::{
    from_json_explained, from_value_explained, quoted_list, require_finite, require_magnitudes,
    require_positive, suggestion, DdmrError, Result, SerdeProblem,
};
use crate::fault::{Fault, FaultKind};
use crate::params::RobotParams;
use crate::reference::Reference;
use crate::rng::{index, uniform};

/// Initial state of the robot (absolute, inertial frame).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct InitialState {
    /// \[m\]
    pub x: f64,
    /// \[m\]
    pub y: f64,
    /// \[rad\]
    pub theta: f64,
    /// [m/s]
    pub v: f64,
    /// [rad/s]
    pub w: f64,
}

/// A partial initial state: the fields given replace the scenario's (reset option).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct InitialStateOverride {
    pub x: Option<f64>,
    pub y: Option<f64>,
    pub theta: Option<f64>,
    pub v: Option<f64>,
    pub w: Option<f64>,
}

impl InitialStateOverride {
    pub fn apply(&self, s: &mut InitialState) {
        if let Some(v) = self.x {
            s.x = v;
        }
        if let Some(v) = self.y {
            s.y = v;
        }
        if let Some(v) = self.theta {
            s.theta = v;
        }
        if let Some(v) = self.v {
            s.v = v;
        }
        if let Some(v) = self.w {
            s.w = v;
        }
    }
}

/// One episode's world.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    pub reference: Reference,
    pub params: RobotParams,
    /// `None`: no fault.
    pub fault: Option<Fault>,
    /// `None`: no disturbance.
    pub disturbance: Option<Disturbance>,
    /// `None`: exact measurements.
    pub sensor_noise: Option<SensorNoise>,
    /// Per-wheel torque limit [N m]; `None`: unlimited.
    pub torque_limit: Option<f64>,
    pub initial_state: InitialState,
}

impl Default for Scenario {
    fn default() -> Self {
        Scenario::paper()
    }
}

impl Scenario {
    /// docs/model.md exactly: sinusoid, 50 % kinematic LOE at 6 s, the paper's
    /// disturbance, nominal parameters, no limit, no noise, start at rest at the origin.
    pub fn paper() -> Self {
        Scenario {
            reference: Reference::paper(),
            params: RobotParams::default(),
            fault: Some(Fault::paper()),
            disturbance: Some(Disturbance::paper()),
            sensor_noise: None,
            torque_limit: None,
            initial_state: InitialState::default(),
        }
    }

    /// The paper scenario without the fault.
    pub fn nominal() -> Self {
        Scenario {
            fault: None,
            ..Scenario::paper()
        }
    }

    /// The paper scenario with its fault in the torques instead of the kinematics:
    /// applied τ_R,L = 0.5 × commanded from 6 s (`torque_loe`), so the velocity loops
    /// see it (docs/model.md §4; the case where the ASMC's adaptation matters).
    pub fn paper_torque_loe() -> Self {
        Scenario {
            fault: Some(Fault {
                kind: FaultKind::TorqueLoe,
                ..Fault::paper()
            }),
            ..Scenario::paper()
        }
    }

    pub fn validate(&self) -> Result<()> {
        require_magnitudes(
            "scenario",
            &serde_json::to_value(self).expect("a scenario always serialises"),
        )?;
        self.reference.validate()?;
        self.params.validate()?;
        if let Some(f) = &self.fault {
            f.validate()?;
        }
        if let Some(d) = &self.disturbance {
            d.validate()?;
        }
        if let Some(n) = &self.sensor_noise {
            n.validate()?;
        }
        if let Some(l) = self.torque_limit {
            require_positive("torque_limit", l)?;
        }
        let s = &self.initial_state;
        require_finite("initial_state.x", s.x)?;
        require_finite("initial_state.y", s.y)?;
        require_finite("initial_state.theta", s.theta)?;
        require_finite("initial_state.v", s.v)?;
        require_finite("initial_state.w", s.w)
    }

    /// Parses and validates a scenario from JSON.
    pub fn from_json(s: &str) -> Result<Scenario> {
        let sc: Scenario = from_json_explained(Some("scenario"), s).map_err(scenario_error)?;
        sc.validate()?;
        Ok(sc)
    }

    pub fn to_json(&self) -> String {
        serde_json::to_string(self).expect("a scenario always serialises")
    }

    /// Validates a scenario given as a parsed document (what the Python boundary hands
    /// over: a dict converted without JSON text), with [`Scenario::from_json`]'s errors.
    pub fn from_value(doc: Value) -> Result<Scenario> {
        let sc: Scenario = from_value_explained(Some("scenario"), doc).map_err(scenario_error)?;
        sc.validate()?;
        Ok(sc)
    }

    /// `self` with the fields of the JSON object `overrides` replaced (objects merge
    /// recursively; an object whose `kind` differs from the base's replaces it whole).
    pub fn with_overrides(&self, overrides: &str) -> Result<Scenario> {
        let ov: Value = serde_json::from_str(overrides)
            .map_err(|e| DdmrError::InvalidScenario(e.to_string()))?;
        self.with_overrides_value(&ov)
    }

    /// [`Scenario::with_overrides`] for a parsed document.
    pub fn with_overrides_value(&self, ov: &Value) -> Result<Scenario> {
        if !ov.is_object() {
            return Err(DdmrError::InvalidScenario(
                "scenario overrides must be a JSON object".into(),
            ));
        }
        let mut base = serde_json::to_value(self).expect("a scenario always serialises");
        merge(&mut base, ov);
        Scenario::from_value(base)
    }

    /// A preset by name (one of [`PRESETS`]).
    pub fn preset(name: &str) -> Result<Scenario> {
        match name {
            "paper" => Ok(Scenario::paper()),
            "nominal" => Ok(Scenario::nominal()),
            "paper_torque_loe" => Ok(Scenario::paper_torque_loe()),
            _ => {
                let names: Vec<&str> = PRESETS.iter().chain(SAMPLERS.iter()).copied().collect();
                Err(DdmrError::config(
                    "scenario",
                    format!("{name:?}"),
                    format!(
                        "not a preset ({}) or a sampler ({}){}",
                        quoted_list(&PRESETS),
                        quoted_list(&SAMPLERS),
                        suggestion(name, &names)
                    ),
                ))
            }
        }
    }
}

/// A scenario's deserialisation error, naming the field it is in.
fn scenario_error(p: SerdeProblem) -> DdmrError {
    DdmrError::InvalidScenario(format!("`{}` = {}: {}", p.field, p.value, p.reason))
}

fn merge(base: &mut Value, ov: &Value) {
    match (base, ov) {
        (Value::Object(b), Value::Object(o)) => {
            for (k, v) in o {
                match b.get_mut(k) {
                    Some(bv) if bv.is_object() && v.is_object() && !kind_changes(bv, v) => {
                        merge(bv, v)
                    }
                    _ => {
                        b.insert(k.clone(), v.clone());
                    }
                }
            }
        }
        (b, o) => *b = o.clone(),
    }
}

fn kind_changes(base: &Value, ov: &Value) -> bool {
    match (base.get("kind"), ov.get("kind")) {
        (Some(a), Some(b)) => a != b,
        _ => false,
    }
}

/// The fixed scenarios by name ([`Scenario::preset`]).
pub const PRESETS: [&str; 3] = ["paper", "nominal", "paper_torque_loe"];
/// The samplers by name: a fresh draw every reset ([`ScenarioSource::from_name`]).
pub const SAMPLERS: [&str; 4] = ["random", "ood", "broad", "torque"];

/// Where a reset takes its scenario from.
// `Fixed` is as large as a scenario (about 320 bytes) and the others are empty: kept
// unboxed, the source stays `Copy` and a reset draws from it without an allocation.
//
// Serialised as the sampler's name or as the fixed scenario's object: the forms
// [`ScenarioSource::parse`] reads (a preset name is read as its fixed scenario).
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(into = "SourceRepr", try_from = "SourceRepr")]
pub enum ScenarioSource {
    /// The same scenario every episode.
    Fixed(Scenario),
    /// A fresh draw of the training distribution every episode (docs/env.md `random`).
    Random,
    /// A fresh draw of the harder, out-of-distribution sampler (docs/env.md `ood`).
    Ood,
    /// A fresh draw of the broader training distribution (`broad`).
    Broad,
    /// A fresh draw of `random` with a torque LOE in every episode (`torque`).
    Torque,
}

impl ScenarioSource {
    /// `random`, `ood`, a preset name, or a complete scenario as a JSON object.
    pub fn parse(spec: &str) -> Result<ScenarioSource> {
        if spec.trim_start().starts_with('{') {
            Ok(ScenarioSource::Fixed(Scenario::from_json(spec)?))
        } else {
            ScenarioSource::from_name(spec)
        }
    }

    /// A name ([`ScenarioSource::parse`]) or a complete scenario as a parsed document.
    pub fn from_value(doc: Value) -> Result<ScenarioSource> {
        match doc {
            Value::String(name) => ScenarioSource::parse(&name),
            other => Scenario::from_value(other).map(ScenarioSource::Fixed),
        }
    }

    /// Preset name or `random` / `ood`.
    pub fn from_name(name: &str) -> Result<ScenarioSource> {
        match name {
            "random" => Ok(ScenarioSource::Random),
            "ood" => Ok(ScenarioSource::Ood),
            "broad" => Ok(ScenarioSource::Broad),
            "torque" => Ok(ScenarioSource::Torque),
            other => Scenario::preset(other).map(ScenarioSource::Fixed),
        }
    }

    /// The sampler's name, `None` for a fixed scenario.
    pub fn sampler_name(&self) -> Option<&'static str> {
        match self {
            ScenarioSource::Fixed(_) => None,
            ScenarioSource::Random => Some("random"),
            ScenarioSource::Ood => Some("ood"),
            ScenarioSource::Broad => Some("broad"),
            ScenarioSource::Torque => Some("torque"),
        }
    }

    /// Checks a fixed scenario (a sampler's draws are valid by construction).
    pub fn validate(&self) -> Result<()> {
        match self {
            ScenarioSource::Fixed(s) => s.validate(),
            _ => Ok(()),
        }
    }

    /// The episode's scenario, drawn from `rng` if random.
    pub fn draw<R: Rng + ?Sized>(&self, rng: &mut R) -> Scenario {
        match self {
            ScenarioSource::Fixed(s) => *s,
            ScenarioSource::Random => sample_random(rng),
            ScenarioSource::Ood => sample_ood(rng),
            ScenarioSource::Broad => sample_broad(rng),
            ScenarioSource::Torque => sample_torque(rng),
        }
    }
}

/// [`ScenarioSource`]'s serialised form.
#[allow(clippy::large_enum_variant)]
#[derive(Serialize, Deserialize)]
#[serde(untagged)]
enum SourceRepr {
    Name(String),
    Fixed(Scenario),
}

impl From<ScenarioSource> for SourceRepr {
    fn from(s: ScenarioSource) -> SourceRepr {
        match s {
            ScenarioSource::Fixed(sc) => SourceRepr::Fixed(sc),
            other => SourceRepr::Name(other.sampler_name().unwrap_or_default().to_string()),
        }
    }
}

impl TryFrom<SourceRepr> for ScenarioSource {
    type Error = DdmrError;
    fn try_from(r: SourceRepr) -> Result<ScenarioSource> {
        match r {
            SourceRepr::Name(n) => ScenarioSource::from_name(&n),
            SourceRepr::Fixed(sc) => Ok(ScenarioSource::Fixed(sc)),
        }
    }
}

/// Sensor noise of the `random` sampler ("small").
pub const RANDOM_SENSOR_NOISE: SensorNoise = SensorNoise {
    position: 0.005,
    heading: 0.005,
    velocity: 0.005,
    angular_velocity: 0.01,
    filter: Some(crate::disturbance::LowPass::DEFAULT),
};

/// Per-wheel torque limit of the `random` sampler [N m].
pub const RANDOM_TORQUE_LIMIT: f64 = 10.0;

/// The samplers' payload change: m0 and I0 uniform over the paper's ranges, the ASMC's
/// default projection bounds (m0 ~ U[17.51, 37.51] kg, I0 ~ U[0.57, 4.57] kg m²).
fn draw_payload<R: Rng + ?Sized>(rng: &mut R) -> RobotParams {
    let AsmcConfig {
        m0_bounds,
        i0_bounds,
        ..
    } = AsmcConfig::default();
    let m0 = uniform(rng, m0_bounds[0], m0_bounds[1]);
    let i0 = uniform(rng, i0_bounds[0], i0_bounds[1]);
    RobotParams::default()
        .with_m0_i0(m0, i0)
        .expect("the sampler's m0, I0 ranges fit the paper's wheels")
}

/// What every sampler draws after the payload and the fault: disturbances up to
/// `dist_scale` × the paper's, a reference (`ood` ranges or not), the initial offset; plus
/// the `random` sensors and torque limit.
fn finish_draw<R: Rng + ?Sized>(
    rng: &mut R,
    params: RobotParams,
    fault: Option<Fault>,
    dist_scale: f64,
    ood: bool,
) -> Scenario {
    let disturbance = Some(random_disturbance(rng, dist_scale));
    let reference = random_reference(rng, ood);
    let initial_state = offset_start(rng, &reference, 0.5, FRAC_PI_4);
    Scenario {
        reference,
        params,
        fault,
        disturbance,
        sensor_noise: Some(RANDOM_SENSOR_NOISE),
        torque_limit: Some(RANDOM_TORQUE_LIMIT),
        initial_state,
    }
}

/// One draw of the training distribution (docs/env.md `random`). The order of the draws is
/// part of the contract (a seed must give the same scenario forever): payload, fault,
/// disturbance, reference, initial offset.
pub fn sample_random<R: Rng + ?Sized>(rng: &mut R) -> Scenario {
    let params = draw_payload(rng);
    let fault = match index(rng, 3) {
        0 => None,
        k => {
            let kind = if k == 1 {
                FaultKind::KinematicLoe
            } else {
                FaultKind::TorqueLoe
            };
            // This sampler draws the onset after k_R, k_L.
            let mut f = Fault::draw(rng, kind, 0.0, [0.3, 0.9]);
            f.onset = uniform(rng, 2.0, 14.0);
            Some(f)
        }
    };
    finish_draw(rng, params, fault, 2.0, false)
}

/// One draw of the out-of-distribution sampler (docs/env.md `ood`): severe LOE
/// (k ∈ [0.1, 0.3]), stuck and bias faults, reference parameters outside the training
/// ranges, disturbances up to 3× the paper's.
pub fn sample_ood<R: Rng + ?Sized>(rng: &mut R) -> Scenario {
    let params = draw_payload(rng);
    let onset = uniform(rng, 2.0, 14.0);
    let kind = [
        FaultKind::KinematicLoe,
        FaultKind::TorqueLoe,
        FaultKind::Stuck,
        FaultKind::Bias,
    ][index(rng, 4)];
    let fault = Fault::draw(rng, kind, onset, [0.1, 0.3]);
    finish_draw(rng, params, Some(fault), 3.0, true)
}

/// One draw of the torque-fault distribution `torque` (docs/env.md "Scenarios"):
/// `random`'s payloads, disturbances, references, initial offsets, sensors and limit,
/// with a `torque_loe` in every episode, k_R, k_L ~ U[0.2, 0.9] independently, onset
/// U[2, 14] s (drawn first). The velocity loops see this fault, so the ASMC's adaptation
/// has something to adapt to; the frozen suite `torque` is drawn from it.
pub fn sample_torque<R: Rng + ?Sized>(rng: &mut R) -> Scenario {
    let params = draw_payload(rng);
    let onset = uniform(rng, 2.0, 14.0);
    let fault = Fault::draw(rng, FaultKind::TorqueLoe, onset, [0.2, 0.9]);
    finish_draw(rng, params, Some(fault), 2.0, false)
}

/// One draw of the broader training distribution `broad` (docs/env.md "Scenarios"):
/// `random`'s payloads and references, every fault kind (none, kinematic LOE, torque
/// LOE, stuck, bias, equally likely), LOE k ∈ U[0.2, 0.9] per wheel, bias
/// U[−2, 2] N m per wheel, onset U[1, 16] s, disturbances U[0, 2.5] × the paper's. For
/// training only: `test` and `ood` are unchanged. The draw order is part of the contract.
pub fn sample_broad<R: Rng + ?Sized>(rng: &mut R) -> Scenario {
    let params = draw_payload(rng);
    let kind = index(rng, 5);
    let onset = uniform(rng, 1.0, 16.0);
    let fault = [
        FaultKind::KinematicLoe,
        FaultKind::TorqueLoe,
        FaultKind::Stuck,
        FaultKind::Bias,
    ]
    .get(kind.wrapping_sub(1))
    .map(|&k| Fault::draw(rng, k, onset, [0.2, 0.9]));
    finish_draw(rng, params, fault, 2.5, false)
}

/// Amplitudes U[0, max_scale] × the paper's, each channel on its own, random phases.
fn random_disturbance<R: Rng + ?Sized>(rng: &mut R, max_scale: f64) -> Disturbance {
    let p = Disturbance::paper();
    let a0 = uniform(rng, 0.0, max_scale);
    let a1 = uniform(rng, 0.0, max_scale);
    let ph0 = uniform(rng, 0.0, 2.0 * PI);
    let ph1 = uniform(rng, 0.0, 2.0 * PI);
    Disturbance {
        amplitude: [a0 * p.amplitude[0], a1 * p.amplitude[1]],
        frequency: p.frequency,
        phase: [ph0, ph1],
    }
}

/// A reference from the library. `ood = true` draws from ranges disjoint from training
/// (tighter turns, faster motion).
fn random_reference<R: Rng + ?Sized>(rng: &mut R, ood: bool) -> Reference {
    let kind = index(rng, 5);
    let phase = uniform(rng, 0.0, 2.0 * PI);
    match (kind, ood) {
        (0, false) => Reference::Sinusoid {
            amplitude: uniform(rng, 0.5, 1.5),
            omega: uniform(rng, 0.5, 1.2),
            speed: uniform(rng, 0.6, 1.0),
            phase,
            literal: false,
        },
        (0, true) => Reference::Sinusoid {
            amplitude: uniform(rng, 1.5, 2.0),
            omega: uniform(rng, 1.2, 1.6),
            speed: uniform(rng, 1.0, 1.3),
            phase,
            literal: false,
        },
        (1, false) => Reference::Circle {
            radius: uniform(rng, 1.5, 4.0),
            speed: uniform(rng, 0.5, 1.2),
            phase,
        },
        (1, true) => Reference::Circle {
            radius: uniform(rng, 0.8, 1.5),
            speed: uniform(rng, 1.2, 1.5),
            phase,
        },
        (2, false) => Reference::FigureEight {
            size: uniform(rng, 2.0, 4.0),
            omega: uniform(rng, 0.2, 0.35),
            phase,
        },
        (2, true) => Reference::FigureEight {
            size: uniform(rng, 1.5, 2.0),
            omega: uniform(rng, 0.4, 0.5),
            phase,
        },
        (3, false) => Reference::Lemniscate {
            size: uniform(rng, 2.0, 4.0),
            omega: uniform(rng, 0.2, 0.35),
            phase,
        },
        (3, true) => Reference::Lemniscate {
            size: uniform(rng, 1.5, 2.0),
            omega: uniform(rng, 0.45, 0.6),
            phase,
        },
        (_, false) => {
            let side = uniform(rng, 3.0, 6.0);
            Reference::RoundedSquare {
                side,
                corner_radius: uniform(rng, 0.5, 1.0),
                speed: uniform(rng, 0.5, 1.0),
                phase: phase / (2.0 * PI) * side,
            }
        }
        (_, true) => {
            let side = uniform(rng, 2.0, 3.0);
            Reference::RoundedSquare {
                side,
                corner_radius: uniform(rng, 0.2, 0.5),
                speed: uniform(rng, 1.0, 1.3),
                phase: phase / (2.0 * PI) * side,
            }
        }
    }
}

/// The reference's start pose plus an offset of up to `r_max` [m] (uniform over the
/// disc) and a heading error U[−th_max, th_max], at rest.
fn offset_start<R: Rng + ?Sized>(
    rng: &mut R,
    reference: &Reference,
    r_max: f64,
    th_max: f64,
) -> InitialState {
    let p0 = reference.eval(0.0);
    let rad = r_max * uniform(rng, 0.0, 1.0).sqrt();
    let ang = uniform(rng, -PI, PI);
    let dth = uniform(rng, -th_max, th_max);
    InitialState {
        x: p0.x + rad * ang.cos(),
        y: p0.y + rad * ang.sin(),
        theta: p0.theta + dth,
        v: 0.0,
        w: 0.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::{stream, STREAM_SCENARIO};

    #[test]
    fn json_round_trips() {
        let mut rng = stream(3, STREAM_SCENARIO);
        for _ in 0..50 {
            let s = sample_random(&mut rng);
            assert_eq!(Scenario::from_json(&s.to_json()).unwrap(), s);
            let o = sample_ood(&mut rng);
            assert_eq!(Scenario::from_json(&o.to_json()).unwrap(), o);
        }
        let p = Scenario::paper();
        assert_eq!(Scenario::from_json(&p.to_json()).unwrap(), p);
    }

    #[test]
    fn overrides_merge_and_reject_unknown_fields() {
        let p = Scenario::paper();
        let s = p.with_overrides(r#"{"disturbance": null}"#).unwrap();
        assert_eq!(s.disturbance, None);
        assert_eq!(s.fault, p.fault);
        let s = p.with_overrides(r#"{"fault": {"onset": 3.0}}"#).unwrap();
        assert_eq!(s.fault.unwrap().onset, 3.0);
        assert_eq!(s.fault.unwrap().k_r, 0.5);
        let s = p
            .with_overrides(
                r#"{"reference": {"kind": "circle", "radius": 2.0, "speed": 1.0, "phase": 0.0}}"#,
            )
            .unwrap();
        assert_eq!(s.reference.kind_name(), "circle");
        let e = p.with_overrides(r#"{"fautl": null}"#).unwrap_err();
        assert!(e.to_string().contains("fautl"), "{e}");
        let e = p.with_overrides(r#"{"params": {"mc": -1.0}}"#).unwrap_err();
        assert!(e.to_string().contains("params.mc"), "{e}");
    }
}
