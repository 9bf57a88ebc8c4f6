//! How the controller runs, as one settings type for every driver of it (the command line,
//! the settings file and message of `serve`, the Drive and Evaluate tabs).

use crate::foot_lock::FootLockSettings;

/// How the controller runs: how the user's requests are blended in,
/// the input clamp, the foot lock and the speed correction. One type for `ringside
/// evaluate`, `ringside serve` (flags, a settings file, the `settings` message), the Drive
/// and Evaluate tabs; a JSON object of any subset of its fields sets those
/// (`{"tau": 0.25, "foot_lock": {"enabled": false}}`), an unknown field is refused.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ControlSettings {
    /// Exponent of the stepping blend `s_i = (i / K)^tau` over the future samples (the far
    /// future follows the request, the present the network) (0.25: the near future follows
    /// the request early; against 0.5, a 10-epoch thesis model on two unseen takes stepped
    /// 83-90 % of the asked distance instead of 74-88 %, SPE 13-23 cm instead of 16-34 cm,
    /// docs/benchmarks.md "Stepping blend").
    pub tau: f32,
    /// How strongly a punch pulls the future wrist samples towards its target: sample `i`
    /// of `K` moves `min(1, strength i / K)` of the way (0.5; at 4, with the thesis' window
    /// of 5 future samples, every one after now is at the target, which training tries,
    /// [`crate::train::control_candidates`]).
    pub punch_strength: f32,
    /// Frames after which a punch ends even when the target was not reached (45).
    pub punch_frames: usize,
    /// Frames a punch runs at least before its wrist turning back ends it (10: a punch
    /// takes about 27 frames in the thesis' data, its extension about half).
    pub min_punch_frames: usize,
    /// Clamp the network's normalized inputs to this many training standard deviations
    /// (`None`: no clamp).
    pub input_clamp_std: Option<f32>,
    /// Holding planted feet in place (see [`crate::foot_lock`]).
    pub foot_lock: FootLockSettings,
    /// Gain of the speed correction: while stepping is asked, the request blended into the
    /// trajectory is the asked velocity plus this much of the shortfall of the root's
    /// velocity over the last half second (at most 1.5 times the asked speed, twice with
    /// [`Self::path_feedback`]; 0: none; see [`crate::controller::speed_corrected`]).
    /// 1.0: with the floor-aware foot lock, on 4 models and 1-3 unseen takes each,
    /// stepping at 0.5 m/s went 91-103 % of the way (88-102 % at 0.5), SPE fell on every
    /// pair, FSE stayed within 0.05 cm and the 10-minute soaks kept their figures (docs/benchmarks.md
    /// "Speed correction").
    pub speed_feedback: f32,
    /// Gain of the path term of the speed correction: while a request holds, the request
    /// blended in also makes up `path_feedback x speed_feedback` of the root's lag behind
    /// the path asked since the request began, per half second (see
    /// [`crate::controller::StepPath`]). It brings a network that steps at a share `g` of
    /// what it is asked to the asked way where the speed term alone leaves it at
    /// `(1 + k) g / (1 + k g)` (79 % for g = 0.63, k = 1.5). 0 by default: it asks a weak
    /// network for more than it can step (a quick-preset model's feet off the floor in a
    /// quarter of a soak's frames); training tries it (at 0.5) with the stronger pose
    /// update ([`crate::train::control_candidates`]). On seed 7575 from two unseen takes,
    /// at 0.5 it stepped backward 94 % of the way instead of 81-89 %, SPE 6.7-10.6 cm
    /// instead of 10.9-21.2 (at 1: 98 %, 2.9-4.5 cm; docs/benchmarks.md, "The speed
    /// correction's path term").
    pub path_feedback: f32,
    /// Share of each joint's new position taken from its last position moved on by the
    /// predicted velocity, the rest from the predicted position (MANN's pose update,
    /// `lerp(predicted, last + v dt, 0.5)`; 0: the predicted position alone). Fed back to
    /// the network with the pose. 0.5: on three thesis-preset models from two unseen takes
    /// each, the network's own feet skated 0.20-0.89 cm instead of 0.43-1.36, the shown
    /// feet 0.06-0.22 cm instead of 0.07-0.35, the soak's pelvis stayed under 1.00 m
    /// instead of reaching 1.59 m, and stepping forward went 87-102 % of the way instead of
    /// 91-102 % (docs/benchmarks.md, "Velocity blend").
    pub velocity_blend: f32,
    /// The same for the foot effectors (heels, toes), weighted by the network's own contact
    /// prediction: a foot the network calls planted takes this share from its last position
    /// moved on by its predicted velocity (about zero), one in the air follows the
    /// prediction (the larger of this and `velocity_blend` applies). 0: at 1.0 the same
    /// models' soaks refused up to 62 frames and one model's stepping fell to 79-84 %.
    pub contact_blend: f32,
    /// Hold the pelvis within this many metres of the heights of the recorded take the
    /// controller restarts from (the whole pose moved up or down, fed back so); `None`:
    /// no hold. 0: on three thesis-preset models from two unseen takes each, the 10-minute
    /// soaks' pelvis stayed within 0.87-0.90 m (the takes' own heights) instead of hopping
    /// to 0.94-1.01 m, no punch figure moved, and stepping moved by -8 to +12 points of the
    /// way (docs/benchmarks.md, "Soaks side by side, and the guard as a resting motion");
    /// the soak reports the network's own pelvis beside it.
    pub pelvis_margin_m: Option<f32>,
    /// Step in for a punch whose target lies beyond the arm's reach (by up to half a
    /// metre): while the punch runs, the controller also asks for a step towards the
    /// target, at up to this speed (m/s) and enough to bring it within 90 % of the arm of
    /// the shoulder in a quarter second (see [`crate::controller::reach_step`]; 0: none).
    /// 1: the synthesizer's boxer reaches only 97 % of the arm with its upper body bent,
    /// and the thesis' box reaches 20 cm beyond that; with it seed 9595's model punched the
    /// thesis' 128 targets from unseen take 7272 at 100 % within 10 cm instead of 91.4 %,
    /// PE 2.14 cm instead of 3.86, the random targets at 100 % instead of 98.4 %, with the
    /// shown feet skating at most 0.06 cm (docs/benchmarks.md, "Stepping in for far
    /// punches").
    pub reach_step_m_s: f32,
    /// Hold the facing: turn the future facings towards the facing held, sample `i` of `K`
    /// `facing_hold (i / K)^tau` of the way (see [`crate::controller::hold_facing`]). The
    /// facing held is the one asked last ([`crate::controller::ControlInput::facing`]), else,
    /// while no step is asked, the one the boxer had when it stopped stepping; 0: the
    /// network turns as it likes. 1: without it, a boxer asked nothing turned up to 2 rad
    /// in 5 s on the spot, its planted feet left twisted out of its stance (seed 3737 from
    /// take 4343); with it and [`Self::guard_hold`], seeds 8484, 2929, 3737 and 6060 were
    /// back in guard within 0.88 s after each of the 5 settle breaks of 10-minute soaks from
    /// takes 4343 and 5656, against up to 2.82 s (docs/benchmarks.md, "Holding the facing
    /// and the guard").
    pub facing_hold: f32,
    /// While no step is asked, pull the future wrists of a hand not punching towards its
    /// guard, the median of the take's quiet frames (see
    /// [`crate::recovery::RecoveryPoses::guard_wrists`]): sample `i` of `K` moves
    /// `guard_hold i / K` of the way (0: none). 0.25: without it, a boxer
    /// asked nothing swung its wrists 25-50 cm out of guard about every half second (seeds
    /// 6060 and 8484 from take 4343); at 0.5 (tried with the facing held while stepping
    /// too) seeds 8484, 6060 and 3737 kept a foot on the floor in only 93.6-96.8 % of
    /// their soaks' frames, at 1 two of them refused 432 and 668 frames.
    pub guard_hold: f32,
}

impl ControlSettings {
    /// The punch strengths allowed (at 1 only the far future sample reaches the target; at
    /// 16 all but the first sixteenth of the window).
    pub const PUNCH_STRENGTH: std::ops::RangeInclusive<f32> = 0.0..=16.0;
    /// The speed correction's gains allowed ([`Self::speed_feedback`]).
    pub const SPEED_FEEDBACK: std::ops::RangeInclusive<f32> = 0.0..=5.0;
    /// Its path term's gains allowed ([`Self::path_feedback`]).
    pub const PATH_FEEDBACK: std::ops::RangeInclusive<f32> = 0.0..=4.0;
    /// The step-in speeds allowed ([`Self::reach_step_m_s`]).
    pub const REACH_STEP_M_S: std::ops::RangeInclusive<f32> = 0.0..=2.0;

    /// Checks every field; the error names it, its value and what it allows.
    pub fn validate(&self) -> Result<(), ringside_core::ParamError> {
        use ringside_core::param_check::{count_within, within, within_range};
        if !(self.tau.is_finite() && self.tau > 0.0 && self.tau <= 10.0) {
            return Err(ringside_core::ParamError::new(
                "tau",
                self.tau,
                "in (0, 10]",
            ));
        }
        within_range("punch_strength", self.punch_strength, &Self::PUNCH_STRENGTH)?;
        count_within("punch_frames", self.punch_frames, 1, 600)?;
        count_within(
            "min_punch_frames",
            self.min_punch_frames,
            0,
            self.punch_frames,
        )?;
        if let Some(k) = self.input_clamp_std {
            within("input_clamp_std", k, 0.1, 1000.0)?;
        }
        within_range("speed_feedback", self.speed_feedback, &Self::SPEED_FEEDBACK)?;
        within_range("path_feedback", self.path_feedback, &Self::PATH_FEEDBACK)?;
        within_range("reach_step_m_s", self.reach_step_m_s, &Self::REACH_STEP_M_S)?;
        within("facing_hold", self.facing_hold, 0.0, 1.0)?;
        within("guard_hold", self.guard_hold, 0.0, 1.0)?;
        within("velocity_blend", self.velocity_blend, 0.0, 1.0)?;
        within("contact_blend", self.contact_blend, 0.0, 1.0)?;
        if let Some(m) = self.pelvis_margin_m {
            within("pelvis_margin_m", m, 0.0, 1.0)?;
        }
        let l = &self.foot_lock;
        count_within("foot_lock.release_frames", l.release_frames, 1, 60)?;
        within("foot_lock.max_slip_m", l.max_slip_m, 0.02, 1.0)?;
        within("foot_lock.lift_m", l.lift_m, 0.0, 0.2)?;
        Ok(())
    }
}

/// Why a model's own controller settings (its header's `control`) cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ModelControlError {
    /// Not an object of `ControlSettings` fields.
    #[error("model header field control: {0}")]
    Format(#[from] serde_json::Error),
    /// A field out of its range.
    #[error("model header field control.{0}")]
    Range(#[from] ringside_core::ParamError),
}

impl ControlSettings {
    /// These settings with the fields of `overrides` (a JSON object of any subset of the
    /// fields, `foot_lock`'s included) put over them; an unknown field is refused. Not
    /// checked: call [`Self::validate`].
    pub fn overridden_by(&self, overrides: &serde_json::Value) -> Result<Self, serde_json::Error> {
        fn merge(base: &mut serde_json::Value, over: &serde_json::Value) {
            match (base, over) {
                (serde_json::Value::Object(b), serde_json::Value::Object(o)) => {
                    for (k, v) in o {
                        match b.get_mut(k) {
                            Some(slot) => merge(slot, v),
                            None => {
                                b.insert(k.clone(), v.clone());
                            }
                        }
                    }
                }
                (slot, v) => *slot = v.clone(),
            }
        }
        if !overrides.is_object() {
            return serde_json::from_value(overrides.clone());
        }
        let mut merged = serde_json::to_value(self)?;
        merge(&mut merged, overrides);
        serde_json::from_value(merged)
    }

    /// The fields that differ from the defaults, as a JSON object (what a model header
    /// keeps, so that a later change of a default still reaches the fields a run left).
    #[must_use]
    pub fn differences(&self) -> serde_json::Value {
        fn diff(a: &serde_json::Value, d: &serde_json::Value) -> Option<serde_json::Value> {
            match (a, d) {
                (serde_json::Value::Object(a), serde_json::Value::Object(d)) => {
                    let out: serde_json::Map<_, _> = a
                        .iter()
                        .filter_map(|(k, v)| match d.get(k) {
                            Some(dv) => diff(v, dv).map(|x| (k.clone(), x)),
                            None => Some((k.clone(), v.clone())),
                        })
                        .collect();
                    (!out.is_empty()).then_some(serde_json::Value::Object(out))
                }
                (a, d) => (a != d).then(|| a.clone()),
            }
        }
        let to = |s: &Self| serde_json::to_value(s).unwrap_or_default();
        diff(&to(self), &to(&Self::default()))
            .unwrap_or_else(|| serde_json::Value::Object(serde_json::Map::new()))
    }

    /// [`Self::differences`] in words, `punch strength 4, velocity blend 0.7` (`the
    /// defaults` when none differ).
    #[must_use]
    pub fn differences_text(&self) -> String {
        fn walk(prefix: &str, v: &serde_json::Value, out: &mut Vec<String>) {
            match v {
                serde_json::Value::Object(m) => {
                    for (k, v) in m {
                        walk(&format!("{prefix}{} ", k.replace('_', " ")), v, out);
                    }
                }
                // Each number as the f32 it is (0.7, not 0.699999988079071).
                serde_json::Value::Number(n) => {
                    out.push(format!("{prefix}{}", n.as_f64().unwrap_or(f64::NAN) as f32));
                }
                v => out.push(format!("{prefix}{v}")),
            }
        }
        let mut out = Vec::new();
        walk("", &self.differences(), &mut out);
        if out.is_empty() {
            "the defaults".to_owned()
        } else {
            out.join(", ")
        }
    }

    /// The settings a model's training run chose for it (its header's `control` over the
    /// defaults), else the defaults; checked.
    pub fn of_model(model: &crate::model::Model) -> Result<Self, ModelControlError> {
        let Some(chosen) = &model.header.control else {
            return Ok(Self::default());
        };
        let s = Self::default().overridden_by(chosen)?;
        s.validate()?;
        Ok(s)
    }
}

impl Default for ControlSettings {
    fn default() -> Self {
        Self {
            tau: 0.25,
            punch_strength: 0.5,
            punch_frames: 45,
            min_punch_frames: 10,
            input_clamp_std: None,
            foot_lock: FootLockSettings::default(),
            speed_feedback: 1.0,
            path_feedback: 0.0,
            velocity_blend: 0.5,
            contact_blend: 0.0,
            pelvis_margin_m: Some(0.0),
            reach_step_m_s: 1.0,
            facing_hold: 1.0,
            guard_hold: 0.25,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::ControlSettings;

    #[test]
    fn fields_go_over_a_base_and_only_differences_are_kept() {
        let chosen = ControlSettings {
            velocity_blend: 0.7,
            speed_feedback: 1.5,
            ..ControlSettings::default()
        };
        // What a model header keeps: the two fields that differ, nothing else.
        let kept = chosen.differences();
        assert_eq!(
            kept,
            serde_json::json!({"velocity_blend": 0.7_f32, "speed_feedback": 1.5})
        );
        assert_eq!(
            ControlSettings::default().overridden_by(&kept).unwrap(),
            chosen
        );
        assert_eq!(
            ControlSettings::default().differences(),
            serde_json::json!({})
        );
        // A settings file over the model's own: foot_lock field by field, the rest kept.
        let over = chosen
            .overridden_by(&serde_json::json!({"tau": 0.3, "foot_lock": {"enabled": false}}))
            .unwrap();
        assert!((over.tau - 0.3).abs() < 1e-6);
        assert!(!over.foot_lock.enabled);
        assert_eq!(
            over.foot_lock.release_frames,
            ControlSettings::default().foot_lock.release_frames
        );
        assert!((over.velocity_blend - 0.7).abs() < 1e-6);
        // Unknown fields and non-objects are refused, naming what is wrong.
        let unknown = chosen
            .overridden_by(&serde_json::json!({"velocity_blnd": 0.2}))
            .unwrap_err();
        assert!(unknown.to_string().contains("velocity_blnd"), "{unknown}");
        assert!(chosen.overridden_by(&serde_json::json!(3)).is_err());
    }

    #[test]
    fn differences_read_as_words() {
        let chosen = ControlSettings {
            punch_strength: 4.0,
            velocity_blend: 0.7,
            ..ControlSettings::default()
        };
        let mut lock_off = ControlSettings::default();
        lock_off.foot_lock.enabled = false;
        assert_eq!(
            chosen.differences_text(),
            "punch strength 4, velocity blend 0.7"
        );
        assert_eq!(lock_off.differences_text(), "foot lock enabled false");
        assert_eq!(
            ControlSettings::default().differences_text(),
            "the defaults"
        );
    }
}
