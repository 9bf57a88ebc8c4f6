//! The controller settings every driving command takes (`evaluate`, `serve`): a settings
//! file and the flags for its most used fields, read into the one
//! [`ControlSettings`] type the Drive and Evaluate tabs use too.

use std::path::PathBuf;

use anyhow::Context as _;
use clap::Args;
use ringside_trainer::controller::ControlSettings;

/// Controller flags shared by `evaluate` and `serve`.
#[derive(Debug, Args)]
pub struct ControlArgs {
    /// Controller settings as JSON (any subset of the fields of `ControlSettings`: `tau`,
    /// `punch_strength`, `punch_frames`, `min_punch_frames`, `input_clamp_std`,
    /// `speed_feedback`, `path_feedback`, `velocity_blend`, `contact_blend`, `pelvis_margin_m`, `reach_step_m_s`, `facing_hold`, `guard_hold`, `foot_lock` {`enabled`,
    /// `release_frames`, `max_slip_m`, `lift_m`}); the flags below override it.
    #[arg(long, value_name = "FILE")]
    pub settings: Option<PathBuf>,
    /// Clamp the network's normalized inputs to K training standard deviations.
    #[arg(long, value_name = "K")]
    pub clamp: Option<f32>,
    /// Exponent of the stepping blend over the future samples (default 0.25; smaller
    /// follows the request sooner).
    #[arg(long)]
    pub tau: Option<f32>,
    /// Gain of the stepping speed correction (default 1; 0: none; see docs/benchmarks.md, "Speed correction").
    #[arg(long)]
    pub speed_feedback: Option<f32>,
    /// Gain of the speed correction's path term: also make up the root's lag behind the
    /// path asked since the request began (0 to 4; default 0; training tries 0.5).
    #[arg(long)]
    pub path_feedback: Option<f32>,
    /// Let planted feet follow the network (the controller holds them in place by default).
    #[arg(long)]
    pub no_foot_lock: bool,
    /// Share of each joint's new position taken from its last one moved on by the predicted
    /// velocity (0 to 1; default 0.5, as MANN; 0: the predicted position alone).
    #[arg(long)]
    pub velocity_blend: Option<f32>,
    /// The same for feet the network calls planted, weighted by its contact prediction
    /// (0 to 1).
    #[arg(long)]
    pub contact_blend: Option<f32>,
    /// Hold the pelvis within M metres of the heights of the take the controller starts
    /// from (the whole pose moved up or down; default 0).
    #[arg(long, value_name = "M", conflicts_with = "no_pelvis_hold")]
    pub pelvis_margin: Option<f32>,
    /// Let the pelvis go where the network puts it (no pelvis hold).
    #[arg(long)]
    pub no_pelvis_hold: bool,
    /// Step in for a punch beyond the arm's reach (by up to half a metre), at up to this
    /// speed, m/s (0 to 2; default 1; 0: none).
    #[arg(long, value_name = "M_S")]
    pub reach_step: Option<f32>,
    /// Hold the facing asked last, or while no step is asked the one the boxer stopped
    /// stepping with: the share of the way the far future facing is turned there (0 to 1;
    /// default 1; 0: the network turns as it likes).
    #[arg(long, value_name = "SHARE")]
    pub facing_hold: Option<f32>,
    /// While no step is asked, pull the future wrists of a hand not punching towards the
    /// take's guard: the share of the way at the far future sample (0 to 1; default 0.25;
    /// 0: none).
    #[arg(long, value_name = "SHARE")]
    pub guard_hold: Option<f32>,
}

impl ControlArgs {
    /// `base` (the model's own settings, or the defaults) with the settings file's fields
    /// and then the flags over it, checked; the error names the file or flag and the field.
    pub fn settings_over(&self, base: ControlSettings) -> anyhow::Result<ControlSettings> {
        let mut s = match &self.settings {
            Some(path) => {
                let text = super::read_text_file(path)?;
                let context = || format!("--settings {}", path.display());
                let fields: serde_json::Value =
                    serde_json::from_str(&text).with_context(context)?;
                base.overridden_by(&fields).with_context(context)?
            }
            None => base,
        };
        if let Some(path) = &self.settings {
            s.validate()
                .with_context(|| format!("--settings {}", path.display()))?;
        }
        if self.clamp.is_some() {
            s.input_clamp_std = self.clamp;
        }
        if let Some(t) = self.tau {
            s.tau = t;
        }
        if let Some(k) = self.speed_feedback {
            s.speed_feedback = k;
        }
        if let Some(k) = self.path_feedback {
            s.path_feedback = k;
        }
        if self.no_foot_lock {
            s.foot_lock.enabled = false;
        }
        if let Some(b) = self.velocity_blend {
            s.velocity_blend = b;
        }
        if let Some(b) = self.contact_blend {
            s.contact_blend = b;
        }
        if self.pelvis_margin.is_some() {
            s.pelvis_margin_m = self.pelvis_margin;
        }
        if self.no_pelvis_hold {
            s.pelvis_margin_m = None;
        }
        if let Some(v) = self.reach_step {
            s.reach_step_m_s = v;
        }
        if let Some(v) = self.facing_hold {
            s.facing_hold = v;
        }
        if let Some(v) = self.guard_hold {
            s.guard_hold = v;
        }
        s.validate().map_err(|e| {
            let flag = match e.field.as_str() {
                "tau" => "--tau",
                "speed_feedback" => "--speed-feedback",
                "path_feedback" => "--path-feedback",
                "input_clamp_std" => "--clamp",
                "velocity_blend" => "--velocity-blend",
                "contact_blend" => "--contact-blend",
                "pelvis_margin_m" => "--pelvis-margin",
                "reach_step_m_s" => "--reach-step",
                "facing_hold" => "--facing-hold",
                "guard_hold" => "--guard-hold",
                _ => "--settings",
            };
            anyhow::anyhow!("{flag}: {e}")
        })?;
        Ok(s)
    }
}
