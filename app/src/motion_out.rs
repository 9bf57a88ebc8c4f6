//! Driven motion out as BVH on the take's skeleton, for the Drive tab's Record and
//! `ringside evaluate --record`: joint rotations solved from the driven poses, the file
//! checked and written atomically. A recording also keeps what was asked of the controller
//! ([`RequestLog`]): the punches (with their targets) and the steps taken while stepping
//! was asked become the labels of the recording's take file (origin "requested"), so it
//! opens in the workstation like any labelled capture.

use std::path::{Path, PathBuf};

use anyhow::Context as _;
use glam::Vec3;
use ringside_core::annotate::{
    AnnotationInput, AnnotationParams, Label, Origin, Track, detect_steps,
};
use ringside_core::cleanup::contacts::{ContactParams, detect_contacts};
use ringside_core::io::take::{Fingerprint, TakeFile, save_take, take_path};
use ringside_core::rig::side::Side;
use ringside_core::{Clip, RoleTable, Skeleton};
use ringside_trainer::controller::{ControlInput, Controller};

/// A punch being followed: its first frame, target, and closest approach so far
/// (distance, frame).
#[derive(Clone, Copy, Debug)]
struct OpenPunch {
    start: usize,
    target: Vec3,
    closest: (f32, usize),
}

/// What was asked of a controller while it was recorded, turned into labels: each punch
/// from the frame it was asked to the frame the controller ended it, its apex at the
/// wrist's closest approach to the target; and each step the recorded motion takes (found
/// by the step detector on it) that lifts off while stepping was asked.
#[derive(Debug, Default)]
pub struct RequestLog {
    punches: [Option<OpenPunch>; 2],
    /// Per recorded frame: stepping was asked.
    stepping: Vec<bool>,
    labels: Vec<Label>,
}

impl RequestLog {
    /// The log of a trial that asked for stepping on every one of its `frames` frames and
    /// for no punch (`evaluate`'s stepping protocols).
    #[must_use]
    pub fn stepping_throughout(frames: usize) -> Self {
        Self {
            stepping: vec![true; frames],
            ..Self::default()
        }
    }

    /// Notes frame `frame` (counted from the recording's start) just driven with `input`.
    pub fn push(&mut self, frame: usize, controller: &Controller, input: &ControlInput) {
        let pose = controller.pose();
        let hands = controller.layout().effectors.hands;
        for (hand, &wrist_joint) in hands.iter().enumerate() {
            match (self.punches[hand], controller.punch_target(hand)) {
                (None, Some(target)) => {
                    self.punches[hand] = Some(OpenPunch {
                        start: frame,
                        target,
                        closest: (f32::INFINITY, frame),
                    });
                }
                (Some(open), None) => {
                    self.punches[hand] = None;
                    self.close_punch(hand, open, frame.saturating_sub(1));
                }
                _ => {}
            }
            if let Some(open) = self.punches[hand].as_mut() {
                let d = (pose.positions[wrist_joint] - open.target).length();
                if d < open.closest.0 {
                    open.closest = (d, frame);
                }
            }
        }
        self.stepping.resize(frame, false);
        self.stepping
            .push(Vec3::new(input.velocity.x, 0.0, input.velocity.z).length() > 1e-3);
    }

    fn close_punch(&mut self, hand: usize, open: OpenPunch, end: usize) {
        let (_, apex) = open.closest;
        self.punch(hand, open.start, end, apex, open.target);
    }

    /// Notes a punch asked of `hand` at world `target` that ran over frames
    /// `start..=end`, closest at `apex`.
    pub fn punch(&mut self, hand: usize, start: usize, end: usize, apex: usize, target: Vec3) {
        let end = end.max(start);
        self.labels.push(Label {
            apex: apex.clamp(start, end),
            target_world: Some(target.to_array()),
            confidence: 1.0,
            ..Label::span(
                [Track::LeftPunch, Track::RightPunch][hand.min(1)],
                start,
                end,
                Origin::Requested,
            )
        });
    }

    /// The labels of the recorded `clip` (on a skeleton with `roles`): the punches asked
    /// (one still running at the end ends at the last frame) and the steps the detector
    /// finds on the clip that lift off while stepping was asked.
    pub fn finish(mut self, clip: &Clip, roles: &RoleTable) -> anyhow::Result<Vec<Label>> {
        let last = clip.frame_count().saturating_sub(1);
        for hand in 0..2 {
            if let Some(open) = self.punches[hand].take() {
                self.close_punch(hand, open, last);
            }
        }
        let params = AnnotationParams::default();
        let contacts = detect_contacts(clip, roles, &ContactParams::default())
            .context("the recording's foot contacts")?;
        let input = AnnotationInput::new(clip, roles, &params);
        // Each punch's target in the character frame of its apex, as annotation gives it.
        for l in &mut self.labels {
            if let (Some(w), Some(frame)) = (l.target_world, input.frames.get(l.apex)) {
                l.target_local = Some(frame.point_to_local(Vec3::from_array(w)).to_array());
            }
        }
        for side in Side::BOTH {
            for step in detect_steps(&input, &contacts, side, &params.step) {
                if self.stepping.get(step.start + 1).copied().unwrap_or(false) {
                    self.labels.push(Label {
                        origin: Origin::Requested,
                        confidence: 1.0,
                        ..step
                    });
                }
            }
        }
        let mut labels: Vec<Label> = self.labels.into_iter().filter(|l| l.end <= last).collect();
        labels.sort_by_key(|l| (l.track, l.start));
        for (i, l) in labels.iter_mut().enumerate() {
            l.id = i as u64 + 1;
        }
        Ok(labels)
    }
}

/// Writes `poses` (world joint positions per frame, metres) as BVH on `skeleton`; returns
/// the clip and the bytes written, and the largest distance, metres, between a joint of
/// the written rotations' FK and its driven position.
fn write_clip(
    path: &Path,
    skeleton: &Skeleton,
    frame_time_s: f64,
    poses: &[Vec<Vec3>],
) -> anyhow::Result<(Clip, Vec<u8>, f32)> {
    let (clip, worst_m) = ringside_core::kinematics::from_positions::clip_from_positions(
        skeleton,
        frame_time_s,
        poses,
    );
    ringside_core::io::bvh_write::check_writable(&clip)
        .with_context(|| format!("{}: the driven motion cannot be written", path.display()))?;
    let bytes = ringside_core::io::bvh_write::bvh_string(&clip).into_bytes();
    ringside_core::io::atomic::write_atomic(path, &bytes)
        .with_context(|| format!("writing {}", path.display()))?;
    Ok((clip, bytes, worst_m))
}

/// Writes `poses` as BVH on `skeleton` (see [`write_clip`]); returns the frames written and
/// the FK error, metres.
pub fn write_driven_bvh(
    path: &Path,
    skeleton: &Skeleton,
    frame_time_s: f64,
    poses: &[Vec<Vec3>],
) -> anyhow::Result<(usize, f32)> {
    let (clip, _, worst_m) = write_clip(path, skeleton, frame_time_s, poses)?;
    Ok((clip.frame_count(), worst_m))
}

/// Writes a recording as a take: the BVH (see [`write_driven_bvh`]) and beside it a take
/// file holding what was asked (`requests`, origin "requested"; cleanup off: the driven
/// motion is shown as it was driven). Returns the frames written, the labels and the FK
/// error, metres.
pub fn write_driven_take(
    path: &Path,
    skeleton: &Skeleton,
    roles: &RoleTable,
    frame_time_s: f64,
    poses: &[Vec<Vec3>],
    requests: RequestLog,
) -> anyhow::Result<(usize, usize, f32)> {
    let (clip, bytes, worst_m) = write_clip(path, skeleton, frame_time_s, poses)?;
    let mut take = TakeFile::new(Fingerprint::of(path, &bytes, clip.frame_count()));
    take.cleanup_enabled = false;
    take.labels = requests.finish(&clip, roles)?;
    save_take(&take_path(path), &take)?;
    Ok((clip.frame_count(), take.labels.len(), worst_m))
}

/// The first free `STEM.drive-NNN.bvh` beside `take` (`take.bvh` -> `take.drive-001.bvh`),
/// so a recording never replaces a file.
#[must_use]
pub fn next_recording_path(take: &Path) -> PathBuf {
    let stem = take
        .file_stem()
        .map_or_else(|| "take".to_owned(), |s| s.to_string_lossy().into_owned());
    let dir = take.parent().unwrap_or_else(|| Path::new("."));
    (1..100_000)
        .map(|i| dir.join(format!("{stem}.drive-{i:03}.bvh")))
        .find(|p| !p.exists())
        .unwrap_or_else(|| dir.join(format!("{stem}.drive.bvh")))
}

#[cfg(test)]
mod tests {
    use super::{RequestLog, next_recording_path, write_driven_take};

    /// A recording re-imports with its joints where they were driven: 120 frames of the
    /// sample's own poses written as a take and loaded back (units, up axis and all) put
    /// every joint within 1 mm, and the take file opens with the fingerprint matching.
    #[test]
    fn a_recorded_take_reimports_within_a_millimetre() {
        let sample = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../sample_data/sparring_2min.bvh");
        let capture = ringside_core::load_capture(&sample, &ringside_core::LoadOptions::default())
            .expect("the sample loads");
        let joints = capture.clip.joint_count();
        let all = ringside_core::kinematics::fk::world_positions(&capture.clip);
        let poses: Vec<Vec<glam::Vec3>> = (0..120)
            .map(|f| all[f * joints..(f + 1) * joints].to_vec())
            .collect();
        let tmp = tempfile::tempdir().expect("temp dir");
        let dir = tmp.path();
        let path = dir.join("take.drive-001.bvh");
        let (frames, _, worst_m) = write_driven_take(
            &path,
            &capture.clip.skeleton,
            &capture.roles,
            capture.clip.frame_time_s,
            &poses,
            RequestLog::stepping_throughout(120),
        )
        .expect("writes");
        assert_eq!(frames, 120);
        let opened =
            ringside_core::io::take::open_take(&path, &ringside_core::LoadOptions::default())
                .expect("opens");
        assert!(
            opened.existed && opened.notices.is_empty(),
            "{:?}",
            opened.notices
        );
        let back = ringside_core::kinematics::fk::world_positions(&opened.capture.clip);
        assert_eq!(back.len(), 120 * joints);
        let worst_back = poses
            .iter()
            .flatten()
            .zip(&back)
            .map(|(a, b)| (*a - *b).length())
            .fold(0.0_f32, f32::max);
        println!(
            "solved rotations within {:.3} mm, re-imported within {:.3} mm",
            worst_m * 1000.0,
            worst_back * 1000.0
        );
        assert!(worst_back < 1e-3, "{worst_back} m");
    }

    #[test]
    fn recordings_are_numbered_and_never_replace_a_file() {
        let tmp = tempfile::tempdir().expect("temp dir");
        let dir = tmp.path();
        let take = dir.join("take.bvh");
        let first = next_recording_path(&take);
        assert_eq!(first, dir.join("take.drive-001.bvh"));
        std::fs::write(&first, "x").expect("write");
        assert_eq!(next_recording_path(&take), dir.join("take.drive-002.bvh"));
    }
}
