//! Parameters of the sparring synthesizer: length, seed, body size and suit artifacts.

use serde::{Deserialize, Serialize};

use crate::annotate::target_volume::TargetVolume;
use crate::param_check::{ParamError, within};

/// Suit artifacts added on top of the clean motion; each is off at 0.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ArtifactParams {
    /// Horizontal drift of a planted foot over one contact, metres (real suits: a few cm).
    pub foot_slide_m: f32,
    /// Standard deviation of per-frame joint rotation noise, degrees.
    pub jitter_deg: f32,
    /// Amplitude of the slow drift of the root height, metres.
    pub root_drift_m: f32,
    /// Fraction of punches thrown as too-slow "half punches" (part of the motion script, so
    /// the clean take has them too; the truth file marks them).
    pub half_punch_fraction: f32,
}

impl ArtifactParams {
    /// No artifacts at all.
    pub const NONE: Self = Self {
        foot_slide_m: 0.0,
        jitter_deg: 0.0,
        root_drift_m: 0.0,
        half_punch_fraction: 0.0,
    };
    /// What a good Xsens session looks like.
    pub const DEFAULT: Self = Self {
        foot_slide_m: 0.04,
        jitter_deg: 0.1,
        root_drift_m: 0.015,
        half_punch_fraction: 0.06,
    };
    /// A bad day: loose straps, magnetic disturbance.
    pub const HEAVY: Self = Self {
        foot_slide_m: 0.10,
        jitter_deg: 0.8,
        root_drift_m: 0.04,
        half_punch_fraction: 0.15,
    };

    /// Preset by name: `none`, `default`, `heavy`.
    #[must_use]
    pub fn preset(name: &str) -> Option<Self> {
        match name {
            "none" => Some(Self::NONE),
            "default" => Some(Self::DEFAULT),
            "heavy" => Some(Self::HEAVY),
            _ => None,
        }
    }
}

impl Default for ArtifactParams {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// Everything that decides a synthesized take.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SynthParams {
    /// Length of the take, minutes (default 2).
    pub minutes: f64,
    /// Seed of every random choice; the same seed gives the same bytes.
    pub seed: u64,
    /// Standing height of the boxer, metres (default 1.78); bone lengths scale with it.
    pub height_m: f32,
    /// Suit artifacts.
    pub artifacts: ArtifactParams,
    /// The box per hand the punches aim over, character-local (for the thesis' real-data
    /// box scaled to the boxer, [`TargetVolume::thesis_for_height`]; `synth --volume
    /// thesis`). Targets beyond the arm's reach make the upper body bend towards them, nearer
    /// ones are moved out to 72-85 % of the arm. `None` (the default, and the shipped sample):
    /// the first synthesizer's narrow aiming at head and body height straight ahead (a box
    /// of about 22 x 48 x 17 cm for the left hand).
    #[serde(default)]
    pub target_volume: Option<TargetVolume>,
}

impl Default for SynthParams {
    fn default() -> Self {
        Self {
            minutes: 2.0,
            seed: 1,
            height_m: 1.78,
            artifacts: ArtifactParams::DEFAULT,
            target_volume: None,
        }
    }
}

impl SynthParams {
    /// Checks ranges; the message names the field.
    pub fn validate(&self) -> Result<(), ParamError> {
        if !(self.minutes.is_finite() && self.minutes > 0.0 && self.minutes <= 120.0) {
            return Err(ParamError::new("minutes", self.minutes, "in (0, 120]"));
        }
        within("height_m", self.height_m, 1.2, 2.3)?;
        let a = &self.artifacts;
        for (name, v, max) in [
            ("artifacts.foot_slide_m", a.foot_slide_m, 0.5),
            ("artifacts.jitter_deg", a.jitter_deg, 10.0),
            ("artifacts.root_drift_m", a.root_drift_m, 0.5),
            ("artifacts.half_punch_fraction", a.half_punch_fraction, 1.0),
        ] {
            within(name, v, 0.0, max)?;
        }
        if let Some(v) = &self.target_volume {
            for (hand, b) in [("left", &v.left), ("right", &v.right)] {
                for axis in 0..3 {
                    let field = format!("target_volume.{hand}.lo[{axis}]");
                    within(&field, b.lo[axis], -2.0, 3.0)?;
                    within(&field.replace(".lo", ".hi"), b.hi[axis], b.lo[axis], 3.0)?;
                }
            }
        }
        Ok(())
    }
}
