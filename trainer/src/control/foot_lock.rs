//! Foot locking for the live controller: a foot the network predicts planted stays where it
//! landed (its heel while the heel is down, its toe while only the toe is), the leg reaching
//! it by two-bone IK from the hip; on lift-off the correction fades over a few frames.
//! The network predicts joint positions, and a foot it calls planted still drifts a little
//! each frame; fed back, the drift is what the next frame builds on (MANN and PFNN lock
//! their feet the same way).

use glam::Vec3;
use ringside_core::kinematics::ik::two_bone_ik;

/// How planted feet are held.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FootLockSettings {
    /// Hold planted feet at all (true).
    pub enabled: bool,
    /// Frames a released foot takes to get back to where the network puts it (8: 0.13 s).
    pub release_frames: usize,
    /// A lock further than this from where the network puts the foot is let go, metres
    /// (0.2: the network means to move the foot, or the root has moved away from it).
    pub max_slip_m: f32,
    /// How high a released foot is carried above the floor mid-way, metres (0.04), when the
    /// floor is known: a foot that travels along the floor skates, one carried over it steps.
    pub lift_m: f32,
}

impl Default for FootLockSettings {
    fn default() -> Self {
        Self {
            enabled: true,
            release_frames: 8,
            max_slip_m: 0.2,
            lift_m: 0.04,
        }
    }
}

/// One leg's joints, in the feature joint set: hip, knee, ankle (the heel effector), toe.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Leg {
    /// Upper leg joint.
    pub hip: usize,
    /// Lower leg joint.
    pub knee: usize,
    /// Foot joint (the heel contact effector).
    pub ankle: usize,
    /// Toe joint (the toe contact effector).
    pub toe: usize,
}

impl Leg {
    /// The leg ending in `ankle` and `toe`, going up `parents`; `None` when the ankle has no
    /// grandparent.
    #[must_use]
    pub fn from_parents(ankle: usize, toe: usize, parents: &[Option<usize>]) -> Option<Self> {
        let knee = (*parents.get(ankle)?)?;
        let hip = (*parents.get(knee)?)?;
        Some(Self {
            hip,
            knee,
            ankle,
            toe,
        })
    }
}

/// What one foot holds.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Hold {
    /// The locked point (0 heel, 1 toe) and where it is held, world.
    anchor: Option<(usize, Vec3)>,
    /// Offset applied to the foot last frame (the lock's or the swing's, without the lift
    /// over the floor).
    correction: Vec3,
    /// A released foot on its way back to the prediction: the offset it left with and the
    /// frames it has swung.
    swing: Option<(Vec3, usize)>,
    /// Where the toe is held while heel and toe are both down (the foot does not turn on
    /// the floor).
    toe: Option<Vec3>,
    /// The toe's offset from where the foot's move put it, last frame (fades after release).
    toe_offset: Vec3,
}

/// The lock state of both feet between frames.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FootLock {
    holds: [Hold; 2],
}

/// 0 at 0, 1 at 1, flat at both ends (`6t^5 - 15t^4 + 10t^3`).
fn smootherstep(t: f32) -> f32 {
    let t = t.clamp(0.0, 1.0);
    t * t * t * (t * (6.0 * t - 15.0) + 10.0)
}

impl FootLock {
    /// Moves the feet of `pose` (world positions, on the skeleton's bone lengths) to where
    /// they are held: `planted` is (heel L, toe L, heel R, toe R), `floor` the height of
    /// each of those effectors standing on the floor, when known.
    ///
    /// A planted foot stays where it landed, on the floor. A foot the network lifts, or
    /// one it drags further than [`FootLockSettings::max_slip_m`], swings back to the
    /// network's foot over [`FootLockSettings::release_frames`], carried
    /// [`FootLockSettings::lift_m`] over the floor on the way; a free foot never goes
    /// below the floor.
    pub fn apply(
        &mut self,
        pose: &mut [Vec3],
        planted: [bool; 4],
        legs: &[Leg; 2],
        floor: Option<[f32; 4]>,
        settings: &FootLockSettings,
    ) {
        let frames = settings.release_frames.max(1);
        let fade = 1.0 - 1.0 / frames as f32;
        for (side, leg) in legs.iter().enumerate() {
            let hold = &mut self.holds[side];
            let point = |k: usize| if k == 0 { leg.ankle } else { leg.toe };
            let rest = |k: usize| floor.map(|h| h[2 * side + k]);
            let down = if planted[2 * side] {
                Some(0)
            } else if planted[2 * side + 1] {
                Some(1)
            } else {
                None
            };
            // A swinging foot lands before it is held again.
            let down = down.filter(|_| hold.swing.is_none());
            if let Some(k) = down {
                let predicted = pose[point(k)];
                let mut anchor = match (hold.anchor, hold.toe) {
                    (Some((held, at)), _) if held == k => at,
                    // Heel lifts, toe stays: keep the toe where it was held.
                    (_, Some(toe)) if k == 1 => toe,
                    // A new lock: hold the point where the foot is shown now, so nothing
                    // jumps sideways.
                    _ => predicted + hold.correction,
                };
                if let Some(h) = rest(k) {
                    anchor.y = h;
                }
                let c = anchor - predicted;
                if Vec3::new(c.x, 0.0, c.z).length() > settings.max_slip_m {
                    hold.anchor = None;
                    hold.swing = Some((hold.correction, 0));
                } else {
                    hold.anchor = Some((k, anchor));
                    hold.correction = c;
                }
            } else {
                if hold.swing.is_none() && (hold.anchor.is_some() || hold.correction != Vec3::ZERO)
                {
                    hold.swing = Some((hold.correction, 0));
                }
                hold.anchor = None;
            }
            let mut carried = 0.0;
            if let Some((from, done)) = hold.swing {
                let t = (done + 1) as f32 / frames as f32;
                hold.correction = from * (1.0 - smootherstep(t));
                carried = settings.lift_m * (std::f32::consts::PI * t).sin();
                hold.swing = (done + 1 < frames).then_some((from, done + 1));
            }
            if hold.correction.length_squared() < 1e-10 {
                hold.correction = Vec3::ZERO;
            }
            // A foot not held on the floor is kept over it (by `carried` while it swings).
            let lift = match (hold.anchor, rest(0), rest(1)) {
                (None, Some(heel), Some(toe)) => (heel + carried
                    - (pose[leg.ankle].y + hold.correction.y))
                    .max(toe + carried - (pose[leg.toe].y + hold.correction.y))
                    .max(0.0),
                _ => 0.0,
            };
            let offset = hold.correction + Vec3::new(0.0, lift, 0.0);
            if offset != Vec3::ZERO {
                reach(pose, leg, offset);
            }
            let heel_and_toe = matches!(hold.anchor, Some((0, _))) && planted[2 * side + 1];
            let toe_now = pose[leg.toe];
            let wanted = if heel_and_toe {
                let at = hold.toe.unwrap_or_else(|| {
                    let mut at = toe_now + hold.toe_offset;
                    if let Some(h) = rest(1) {
                        at.y = h;
                    }
                    at
                });
                hold.toe = Some(at);
                at
            } else {
                hold.toe = None;
                hold.toe_offset = if down == Some(1) {
                    // The toe is the lock point: the foot's move already holds it.
                    Vec3::ZERO
                } else {
                    hold.toe_offset * fade
                };
                toe_now + hold.toe_offset
            };
            if (wanted - toe_now).length_squared() < 1e-10 {
                hold.toe_offset = Vec3::ZERO;
                continue;
            }
            // Turn the foot about the ankle towards the held toe, keeping its length.
            let ankle = pose[leg.ankle];
            let foot = toe_now - ankle;
            let turned = ankle + (wanted - ankle).normalize_or(foot) * foot.length();
            hold.toe_offset = turned - toe_now;
            pose[leg.toe] = turned;
        }
    }
}

/// Moves the ankle and toe of `leg` by `offset`, bending the knee in its present plane.
fn reach(pose: &mut [Vec3], leg: &Leg, offset: Vec3) {
    let hip = pose[leg.hip];
    let knee = pose[leg.knee];
    let ankle = pose[leg.ankle];
    let thigh = (knee - hip).length();
    let shin = (ankle - knee).length();
    // Bend towards where the knee points now, away from the hip-ankle line.
    let line = (ankle - hip).normalize_or(Vec3::NEG_Y);
    let pole = (knee - hip) - line * (knee - hip).dot(line);
    let solved = two_bone_ik(hip, ankle + offset, thigh, shin, pole);
    let moved = solved.end - ankle;
    pose[leg.knee] = solved.mid;
    pose[leg.ankle] = solved.end;
    pose[leg.toe] += moved;
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two slightly bent legs 20 cm apart: hip at 0.9 m, knee 0.5 m (6 cm forward), ankle
    /// 0.1 m, toe 15 cm ahead of the ankle; joints 0-3 left, 4-7 right.
    fn leg_pose() -> Vec<Vec3> {
        [-0.1_f32, 0.1]
            .into_iter()
            .flat_map(|x| {
                [
                    Vec3::new(x, 0.9, 0.0),
                    Vec3::new(x, 0.5, 0.06),
                    Vec3::new(x, 0.1, 0.0),
                    Vec3::new(x, 0.03, 0.15),
                ]
            })
            .collect()
    }

    const LEGS: [Leg; 2] = [
        Leg {
            hip: 0,
            knee: 1,
            ankle: 2,
            toe: 3,
        },
        Leg {
            hip: 4,
            knee: 5,
            ankle: 6,
            toe: 7,
        },
    ];

    fn lengths(p: &[Vec3]) -> [f32; 3] {
        [
            (p[1] - p[0]).length(),
            (p[2] - p[1]).length(),
            (p[3] - p[2]).length(),
        ]
    }

    #[test]
    fn a_planted_heel_stays_put_while_the_body_moves() {
        let settings = FootLockSettings::default();
        let mut lock = FootLock::default();
        let legs = LEGS;
        let first = leg_pose();
        let mut pose = first.clone();
        lock.apply(
            &mut pose,
            [true, false, true, false],
            &legs,
            None,
            &settings,
        );
        assert_eq!(
            pose, first,
            "the first planted frame holds the foot where it is"
        );
        // The network slides the whole leg 2 cm forward per frame for 5 frames.
        for f in 1..=5 {
            let mut pose: Vec<Vec3> = first
                .iter()
                .map(|&p| p + Vec3::new(0.0, 0.0, 0.02 * f as f32))
                .collect();
            lock.apply(
                &mut pose,
                [true, false, true, false],
                &legs,
                None,
                &settings,
            );
            assert!(
                (pose[2] - first[2]).length() < 1e-5,
                "frame {f}: the ankle stays within 0.01 mm of where it landed, moved {:?}",
                pose[2] - first[2]
            );
            assert!(
                (pose[6] - first[6]).length() < 1e-5,
                "frame {f}: the right ankle too"
            );
            for (now, then) in lengths(&pose).into_iter().zip(lengths(&first)) {
                assert!(
                    (now - then).abs() < 1e-5,
                    "bone lengths kept: {now} vs {then}"
                );
            }
        }
    }

    #[test]
    fn a_foot_flat_on_the_floor_does_not_turn() {
        let settings = FootLockSettings::default();
        let mut lock = FootLock::default();
        let first = leg_pose();
        let mut pose = first.clone();
        lock.apply(&mut pose, [true; 4], &LEGS, None, &settings);
        // The network turns the left foot about its ankle, 0.1 rad a frame.
        for f in 1..=4 {
            let turn = glam::Quat::from_rotation_y(0.1 * f as f32);
            let mut pose = first.clone();
            pose[3] = pose[2] + turn * (first[3] - first[2]);
            lock.apply(&mut pose, [true; 4], &LEGS, None, &settings);
            assert!(
                (pose[3] - first[3]).length() < 1e-5,
                "frame {f}: the toe stays, moved {:?}",
                pose[3] - first[3]
            );
            assert!(((pose[3] - pose[2]).length() - (first[3] - first[2]).length()).abs() < 1e-5);
        }
        // Toe up (heel still down): the toe turns back towards the prediction over frames.
        let turn = glam::Quat::from_rotation_y(0.4);
        let mut turned = first.clone();
        turned[3] = turned[2] + turn * (first[3] - first[2]);
        let mut pose = turned.clone();
        lock.apply(&mut pose, [true, false, true, true], &LEGS, None, &settings);
        let gap = (pose[3] - turned[3]).length();
        let held = (first[3] - turned[3]).length();
        assert!(gap > 0.5 * held && gap < held, "fading: {gap} of {held}");
        for _ in 0..60 {
            pose = turned.clone();
            lock.apply(&mut pose, [true, false, true, true], &LEGS, None, &settings);
        }
        assert!((pose[3] - turned[3]).length() < 1e-4);
    }

    #[test]
    fn a_lifted_foot_swings_back_to_the_prediction() {
        let settings = FootLockSettings::default();
        let mut lock = FootLock::default();
        let legs = LEGS;
        let first = leg_pose();
        let mut pose = first.clone();
        lock.apply(&mut pose, [true; 4], &legs, None, &settings);
        let slid: Vec<Vec3> = first
            .iter()
            .map(|&p| p + Vec3::new(0.0, 0.0, 0.06))
            .collect();
        let mut pose = slid.clone();
        lock.apply(&mut pose, [true; 4], &legs, None, &settings);
        // Held: 6 cm behind the prediction.
        assert!(((slid[2] - pose[2]).z - 0.06).abs() < 1e-4);
        // Lifted: the gap closes by smootherstep over 8 frames, slowly at first:
        // 6 cm x (1 - smootherstep(1/8) = 0.01602) = 5.904 cm after the first frame, half
        // way after four, none after eight.
        let mut gaps = Vec::new();
        for _ in 0..settings.release_frames {
            let mut p = slid.clone();
            lock.apply(&mut p, [false; 4], &legs, None, &settings);
            gaps.push((slid[2] - p[2]).z);
        }
        assert!((gaps[0] - 0.05904).abs() < 2e-4, "{gaps:?}");
        assert!((gaps[3] - 0.03).abs() < 2e-4, "{gaps:?}");
        assert!(gaps[7].abs() < 1e-6, "{gaps:?}");
        assert!(gaps.windows(2).all(|w| w[1] < w[0]), "{gaps:?}");
    }

    /// The floor under [`leg_pose`]: ankles 10 cm and toes 3 cm above it standing.
    const FLOOR: Option<[f32; 4]> = Some([0.1, 0.03, 0.1, 0.03]);

    #[test]
    fn a_planted_foot_stands_on_the_floor() {
        let settings = FootLockSettings::default();
        let mut lock = FootLock::default();
        // The network puts the whole body 4 cm too low, feet through the floor.
        let sunk: Vec<Vec3> = leg_pose()
            .iter()
            .map(|&p| p - Vec3::new(0.0, 0.04, 0.0))
            .collect();
        for _ in 0..3 {
            let mut pose = sunk.clone();
            lock.apply(&mut pose, [true; 4], &LEGS, FLOOR, &settings);
            for ankle in [2, 6] {
                assert!(
                    (pose[ankle].y - 0.1).abs() < 1e-4,
                    "ankle on the floor: {}",
                    pose[ankle].y
                );
            }
            for toe in [3, 7] {
                // The toe turns about the ankle towards the floor, the foot keeping its
                // 16.55 cm: it ends within 3 mm of its resting height.
                assert!((pose[toe].y - 0.03).abs() < 3e-3, "toe: {}", pose[toe].y);
            }
            for (now, then) in lengths(&pose).into_iter().zip(lengths(&sunk)) {
                assert!((now - then).abs() < 1e-5, "bone lengths kept");
            }
        }
        // A foot in the air is left where it is; one below the floor is lifted onto it.
        let mut pose = sunk.clone();
        pose[6].y += 0.1;
        pose[7].y += 0.1;
        let mut fresh = FootLock::default();
        fresh.apply(&mut pose, [false; 4], &LEGS, FLOOR, &settings);
        assert!((pose[2].y - 0.1).abs() < 1e-4, "left raised: {}", pose[2].y);
        assert!(
            (pose[3].y - 0.03).abs() < 1e-4,
            "its toe too: {}",
            pose[3].y
        );
        assert!(
            (pose[6].y - 0.16).abs() < 1e-5,
            "right untouched: {}",
            pose[6].y
        );
    }

    #[test]
    fn a_dragged_foot_steps_over_the_floor() {
        // Let go at 8 cm, within the reach of the test's legs.
        let settings = FootLockSettings {
            max_slip_m: 0.08,
            ..FootLockSettings::default()
        };
        let mut lock = FootLock::default();
        let first = leg_pose();
        // The network keeps calling the left foot planted while it slides the leg 2.5 cm a
        // frame along the floor (the right foot stays).
        let mut shown = Vec::new();
        for f in 0..16 {
            let mut pose = first.clone();
            for p in &mut pose[..4] {
                p.z += 0.025 * f as f32;
            }
            lock.apply(&mut pose, [true; 4], &LEGS, FLOOR, &settings);
            shown.push(pose);
        }
        let z: Vec<f32> = shown.iter().map(|p| p[2].z).collect();
        let y: Vec<f32> = shown.iter().map(|p| p[2].y).collect();
        // Held until the network is more than 8 cm away (frame 4: 10 cm), then carried to
        // it over frames 4-11, 4 cm over the floor half way (frame 7), and held again where
        // it lands (frame 12: 30 cm) until the next slip.
        assert!(z[..4].iter().all(|z| z.abs() < 1e-5), "{z:?}");
        assert!(z[3..12].windows(2).all(|w| w[1] > w[0]), "{z:?}");
        assert!((y[7] - 0.14).abs() < 1e-3, "{y:?}");
        assert!(
            (z[11] - 0.275).abs() < 1e-4 && (y[11] - 0.1).abs() < 1e-4,
            "{z:?}"
        );
        assert!(z[12..].iter().all(|z| (z - 0.3).abs() < 1e-5), "{z:?}");
        assert!(
            y.iter().all(|&y| y >= 0.1 - 1e-4),
            "never below the floor: {y:?}"
        );
        assert!(shown.iter().all(|p| (p[6] - first[6]).length() < 1e-5));
    }

    #[test]
    fn a_lock_too_far_from_the_prediction_is_let_go() {
        let settings = FootLockSettings::default();
        let mut lock = FootLock::default();
        let legs = LEGS;
        let first = leg_pose();
        let mut pose = first.clone();
        lock.apply(
            &mut pose,
            [true, false, false, false],
            &legs,
            None,
            &settings,
        );
        // The network puts the foot 30 cm away (over max_slip_m = 20 cm): not held there.
        let far: Vec<Vec3> = first
            .iter()
            .map(|&p| p + Vec3::new(0.3, 0.0, 0.0))
            .collect();
        let mut pose = far.clone();
        lock.apply(
            &mut pose,
            [true, false, false, false],
            &legs,
            None,
            &settings,
        );
        assert!((pose[2] - far[2]).length() < 1e-4, "{:?}", pose[2] - far[2]);
    }
}
