//! Foot contact detection: per foot effector (heel = ankle joint, toe), per frame, planted
//! when low and slow, with hysteresis, a majority filter and a minimum span length.
//!
//! Heights are measured from each effector's own resting height (a low percentile of its
//! height over the take), so the rule holds for any skeleton whose ankle sits some
//! centimetres above the sole. Speeds are horizontal, by central differences over
//! `speed_window_frames` either side (smoothing sensor jitter).

use glam::Vec3;
use serde::{Deserialize, Serialize};

use crate::io::mvnx::XsensContacts;
use crate::kinematics::fk::world_positions;
use crate::param_check::{MAX_WINDOW_FRAMES, ParamError, count_within, positive, within};
use crate::rig::clip::Clip;
use crate::rig::roles::{JointRole, RoleTable};

/// The four foot effectors, in Xsens' `footContacts` order.
pub const EFFECTORS: [(JointRole, &str); 4] = [
    (JointRole::LeftFoot, "LeftFoot_Heel"),
    (JointRole::LeftToe, "LeftFoot_Toe"),
    (JointRole::RightFoot, "RightFoot_Heel"),
    (JointRole::RightToe, "RightFoot_Toe"),
];

/// Thresholds of contact detection.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ContactParams {
    /// Enter contact below this height above the effector's resting height, metres (0.035).
    pub height_on_m: f32,
    /// Leave contact above this height, metres (0.05); at least `height_on_m`.
    pub height_off_m: f32,
    /// Enter contact below this horizontal speed, m/s (0.3).
    pub speed_on_m_s: f32,
    /// Leave contact above this horizontal speed, m/s (0.5); at least `speed_on_m_s`.
    pub speed_off_m_s: f32,
    /// Central-difference half-width for speeds, frames (2).
    pub speed_window_frames: usize,
    /// Majority filter width, frames, odd (5); 1 disables it.
    pub filter_frames: usize,
    /// Shorter contact spans (and gaps) are removed, frames (4).
    pub min_span_frames: usize,
    /// Percentile of an effector's heights taken as its resting height (5).
    pub rest_percentile: f32,
    /// Floor height, metres; `None` estimates it from the take.
    pub floor_m: Option<f32>,
}

impl Default for ContactParams {
    fn default() -> Self {
        Self {
            height_on_m: 0.035,
            height_off_m: 0.05,
            speed_on_m_s: 0.3,
            speed_off_m_s: 0.5,
            speed_window_frames: 2,
            filter_frames: 5,
            min_span_frames: 4,
            rest_percentile: 5.0,
            floor_m: None,
        }
    }
}

impl ContactParams {
    /// Checks every field; the error names it, its value and what it allows.
    pub fn validate(&self) -> Result<(), ParamError> {
        for (name, v) in [
            ("contacts.height_on_m", self.height_on_m),
            ("contacts.height_off_m", self.height_off_m),
            ("contacts.speed_on_m_s", self.speed_on_m_s),
            ("contacts.speed_off_m_s", self.speed_off_m_s),
        ] {
            positive(name, v)?;
        }
        if self.height_off_m < self.height_on_m {
            return Err(ParamError::new(
                "contacts.height_off_m",
                self.height_off_m,
                format!("at least height_on_m ({})", self.height_on_m),
            ));
        }
        if self.speed_off_m_s < self.speed_on_m_s {
            return Err(ParamError::new(
                "contacts.speed_off_m_s",
                self.speed_off_m_s,
                format!("at least speed_on_m_s ({})", self.speed_on_m_s),
            ));
        }
        count_within(
            "contacts.speed_window_frames",
            self.speed_window_frames,
            1,
            MAX_WINDOW_FRAMES,
        )?;
        if self.filter_frames.is_multiple_of(2) {
            return Err(ParamError::new(
                "contacts.filter_frames",
                self.filter_frames,
                "odd and at least 1",
            ));
        }
        count_within(
            "contacts.filter_frames",
            self.filter_frames,
            1,
            MAX_WINDOW_FRAMES + 1,
        )?;
        count_within(
            "contacts.min_span_frames",
            self.min_span_frames,
            1,
            MAX_WINDOW_FRAMES,
        )?;
        within("contacts.rest_percentile", self.rest_percentile, 0.0, 50.0)?;
        if let Some(f) = self.floor_m {
            within("contacts.floor_m", f, -10.0, 10.0)?;
        }
        Ok(())
    }
}

/// A run of planted frames `start..end` (end exclusive).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Span {
    /// First planted frame.
    pub start: usize,
    /// One past the last planted frame.
    pub end: usize,
}

/// Contacts of the four effectors over a clip.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ContactTrack {
    /// Effector names (`LeftFoot_Heel`, ...).
    pub labels: Vec<String>,
    /// Joint index of each effector.
    pub joints: Vec<usize>,
    /// Planted flags, `frames` per effector.
    pub planted: Vec<Vec<bool>>,
    /// Resting height of each effector, metres (world y): the median of its heights while
    /// planted (the percentile estimate where it is never planted).
    pub rest_height_m: Vec<f32>,
    /// Floor height, metres.
    pub floor_m: f32,
}

impl ContactTrack {
    /// Number of frames.
    #[must_use]
    pub fn frame_count(&self) -> usize {
        self.planted.first().map_or(0, Vec::len)
    }

    /// Planted spans of one effector.
    #[must_use]
    pub fn spans(&self, effector: usize) -> Vec<Span> {
        spans_of(&self.planted[effector])
    }
}

/// Runs of `true`.
#[must_use]
pub fn spans_of(flags: &[bool]) -> Vec<Span> {
    let mut out = Vec::new();
    let mut start = None;
    for (f, &p) in flags.iter().enumerate() {
        match (p, start) {
            (true, None) => start = Some(f),
            (false, Some(s)) => {
                out.push(Span { start: s, end: f });
                start = None;
            }
            _ => {}
        }
    }
    if let Some(s) = start {
        out.push(Span {
            start: s,
            end: flags.len(),
        });
    }
    out
}

/// Horizontal speeds of one point track, m/s, by central differences over `window` frames.
#[must_use]
pub fn horizontal_speeds(track: &[Vec3], frame_time_s: f64, window: usize) -> Vec<f32> {
    let n = track.len();
    (0..n)
        .map(|f| {
            let a = f.saturating_sub(window);
            let b = (f + window).min(n.saturating_sub(1));
            if b <= a {
                return 0.0;
            }
            let d = track[b] - track[a];
            Vec3::new(d.x, 0.0, d.z).length() / ((b - a) as f64 * frame_time_s) as f32
        })
        .collect()
}

/// The `p`-th percentile of `values` (nearest rank).
#[must_use]
pub fn percentile(values: &[f32], p: f32) -> f32 {
    if values.is_empty() {
        return 0.0;
    }
    let mut v = values.to_vec();
    let last = v.len() - 1;
    let k = (((p / 100.0) * last as f32).round() as usize).min(last);
    let (_, x, _) = v.select_nth_unstable_by(k, f32::total_cmp);
    *x
}

/// Per-effector world positions of a clip: `tracks[effector][frame]`.
#[must_use]
pub fn effector_tracks(clip: &Clip, roles: &RoleTable) -> (Vec<usize>, Vec<Vec<Vec3>>) {
    effector_tracks_of(&world_positions(clip), clip.joint_count(), roles)
}

/// [`effector_tracks`] from world positions already computed (frame-major, `joint_count`
/// joints per frame).
#[must_use]
pub fn effector_tracks_of(
    positions: &[Vec3],
    joint_count: usize,
    roles: &RoleTable,
) -> (Vec<usize>, Vec<Vec<Vec3>>) {
    let joints: Vec<usize> = EFFECTORS
        .iter()
        .map(|(role, _)| {
            roles
                .get(*role)
                .or_else(|| {
                    roles.get(if role_is_left(*role) {
                        JointRole::LeftFoot
                    } else {
                        JointRole::RightFoot
                    })
                })
                .unwrap_or(0)
        })
        .collect();
    let tracks = joints
        .iter()
        .map(|&j| {
            positions
                .chunks_exact(joint_count.max(1))
                .map(|frame| frame[j])
                .collect()
        })
        .collect();
    (joints, tracks)
}

fn role_is_left(role: JointRole) -> bool {
    matches!(role, JointRole::LeftFoot | JointRole::LeftToe)
}

/// Detects contacts of the four foot effectors.
pub fn detect_contacts(
    clip: &Clip,
    roles: &RoleTable,
    params: &ContactParams,
) -> Result<ContactTrack, ParamError> {
    let (joints, tracks) = effector_tracks(clip, roles);
    detect_contacts_on_tracks(joints, &tracks, clip.frame_time_s, params)
}

/// Detects contacts from effector tracks (`tracks[effector][frame]`, world positions of the
/// effector joints `joints`) sampled every `frame_time_s`.
pub fn detect_contacts_on_tracks(
    joints: Vec<usize>,
    tracks: &[Vec<Vec3>],
    frame_time_s: f64,
    params: &ContactParams,
) -> Result<ContactTrack, ParamError> {
    params.validate()?;
    let mut planted = Vec::with_capacity(4);
    let mut rest_height_m = Vec::with_capacity(4);
    for track in tracks {
        let heights: Vec<f32> = track.iter().map(|p| p.y).collect();
        let rest = percentile(&heights, params.rest_percentile);
        rest_height_m.push(rest);
        let speeds = horizontal_speeds(track, frame_time_s, params.speed_window_frames);
        let mut flags = Vec::with_capacity(track.len());
        let mut on = false;
        for (h, v) in heights.iter().zip(&speeds) {
            let h = h - rest;
            on = if on {
                h <= params.height_off_m && *v <= params.speed_off_m_s
            } else {
                h <= params.height_on_m && *v <= params.speed_on_m_s
            };
            flags.push(on);
        }
        let flags = majority_filter(&flags, params.filter_frames);
        let flags = remove_short_runs(flags, params.min_span_frames);
        let planted_heights: Vec<f32> = heights
            .iter()
            .zip(&flags)
            .filter(|(_, p)| **p)
            .map(|(h, _)| *h)
            .collect();
        if !planted_heights.is_empty() {
            *rest_height_m.last_mut().unwrap_or(&mut 0.0) = percentile(&planted_heights, 50.0);
        }
        planted.push(flags);
    }
    // The floor: where the lowest effector rests, unless given.
    let floor_m = params
        .floor_m
        .unwrap_or_else(|| rest_height_m.iter().copied().fold(f32::INFINITY, f32::min));
    Ok(ContactTrack {
        labels: EFFECTORS.iter().map(|(_, n)| (*n).to_owned()).collect(),
        joints,
        planted,
        rest_height_m,
        floor_m,
    })
}

/// Majority vote over a centred window of `width` frames (odd).
#[must_use]
pub fn majority_filter(flags: &[bool], width: usize) -> Vec<bool> {
    if width <= 1 {
        return flags.to_vec();
    }
    let half = width / 2;
    let n = flags.len();
    let mut prefix = vec![0usize; n + 1];
    for (i, &f) in flags.iter().enumerate() {
        prefix[i + 1] = prefix[i] + usize::from(f);
    }
    (0..n)
        .map(|i| {
            let a = i.saturating_sub(half);
            let b = (i + half + 1).min(n);
            2 * (prefix[b] - prefix[a]) > b - a
        })
        .collect()
}

/// Removes runs (of either value) shorter than `min` frames by merging them into their
/// neighbours: short gaps inside a contact are filled first, then short contacts dropped.
#[must_use]
pub fn remove_short_runs(mut flags: Vec<bool>, min: usize) -> Vec<bool> {
    if min <= 1 {
        return flags;
    }
    for value in [false, true] {
        let n = flags.len();
        let mut i = 0;
        while i < n {
            if flags[i] != value {
                i += 1;
                continue;
            }
            let start = i;
            while i < n && flags[i] == value {
                i += 1;
            }
            let interior = start > 0 && i < n;
            if i - start < min && (interior || value) {
                for f in &mut flags[start..i] {
                    *f = !value;
                }
            }
        }
    }
    flags
}

/// Agreement of our contacts with a capture's own (MVNX `footContacts`), per effector that
/// both name, in our order; frames past the shorter of the two are left out.
#[must_use]
pub fn agreement_with_xsens(
    ours: &ContactTrack,
    theirs: &XsensContacts,
) -> Vec<(String, Agreement)> {
    let width = theirs.labels.len();
    ours.labels
        .iter()
        .zip(&ours.planted)
        .filter_map(|(label, planted)| {
            let column = theirs.labels.iter().position(|l| l == label)?;
            let flags: Vec<bool> = (0..theirs.frame_count())
                .map(|f| theirs.flags[f * width + column])
                .collect();
            Some((label.clone(), agreement(planted, &flags)))
        })
        .collect()
}

/// Per-frame agreement of two contact tracks of one effector.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Agreement {
    /// Fraction of frames where both agree.
    pub accuracy: f64,
    /// Precision of `ours` against `theirs` for the planted class.
    pub precision: f64,
    /// Recall.
    pub recall: f64,
    /// F1 of the planted class.
    pub f1: f64,
}

/// Agreement of `ours` with the reference `theirs` (planted = positive class).
#[must_use]
pub fn agreement(ours: &[bool], theirs: &[bool]) -> Agreement {
    let n = ours.len().min(theirs.len());
    let (mut tp, mut fp, mut fneg, mut same) = (0usize, 0usize, 0usize, 0usize);
    for (a, b) in ours.iter().zip(theirs).take(n) {
        match (a, b) {
            (true, true) => tp += 1,
            (true, false) => fp += 1,
            (false, true) => fneg += 1,
            (false, false) => {}
        }
        same += usize::from(a == b);
    }
    let ratio = |a: usize, b: usize| if b == 0 { 1.0 } else { a as f64 / b as f64 };
    let precision = ratio(tp, tp + fp);
    let recall = ratio(tp, tp + fneg);
    let f1 = if precision + recall > 0.0 {
        2.0 * precision * recall / (precision + recall)
    } else {
        0.0
    };
    Agreement {
        accuracy: ratio(same, n),
        precision,
        recall,
        f1,
    }
}
