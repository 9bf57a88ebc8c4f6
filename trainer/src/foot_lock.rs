//! Foot locking for the live controller: a foot the network predicts planted stays where it
//! landed (its heel while the heel is down, its toe while only the toe is), the leg reaching
//! it by two-bone IK from the hip; on lift-off the correction fades over a few frames.
//! The network predicts joint positions, and a foot it calls planted still drifts a little
//! each frame; fed back, the drift is what the next frame builds on (MANN and PFNN lock
//! their feet the same way).

use glam::Vec3;
use ringside_core::kinematics::ik::two_bone_ik;

/// How planted feet are held.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FootLockSettings {
    /// Hold planted feet at all (true).
    pub enabled: bool,
    /// Frames over which the correction fades once the foot lifts (6: 0.1 s).
    pub release_frames: usize,
    /// A lock further than this from where the network puts the foot is let go, metres
    /// (0.2: the network means to move the foot, or the root has moved away from it).
    pub max_slip_m: f32,
}

impl Default for FootLockSettings {
    fn default() -> Self {
        Self {
            enabled: true,
            release_frames: 6,
            max_slip_m: 0.2,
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
    /// Offset applied to the foot last frame.
    correction: Vec3,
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

impl FootLock {
    /// Moves the feet of `pose` (world positions, on the skeleton's bone lengths) to where
    /// they are held: `planted` is (heel L, toe L, heel R, toe R).
    pub fn apply(
        &mut self,
        pose: &mut [Vec3],
        planted: [bool; 4],
        legs: &[Leg; 2],
        settings: &FootLockSettings,
    ) {
        let fade = if settings.release_frames == 0 {
            0.0
        } else {
            1.0 - 1.0 / settings.release_frames as f32
        };
        for (side, leg) in legs.iter().enumerate() {
            let hold = &mut self.holds[side];
            let point = |k: usize| if k == 0 { leg.ankle } else { leg.toe };
            let down = if planted[2 * side] {
                Some(0)
            } else if planted[2 * side + 1] {
                Some(1)
            } else {
                None
            };
            if let Some(k) = down {
                let predicted = pose[point(k)];
                let anchor = match (hold.anchor, hold.toe) {
                    (Some((held, at)), _) if held == k => at,
                    // Heel lifts, toe stays: keep the toe where it was held.
                    (_, Some(toe)) if k == 1 => toe,
                    // A new lock: hold the point where the foot is shown now, so nothing
                    // jumps.
                    _ => predicted + hold.correction,
                };
                let c = anchor - predicted;
                if Vec3::new(c.x, 0.0, c.z).length() > settings.max_slip_m {
                    hold.anchor = None;
                    hold.correction *= fade;
                } else {
                    hold.anchor = Some((k, anchor));
                    hold.correction = c;
                }
            } else {
                hold.anchor = None;
                hold.correction *= fade;
            }
            if hold.correction.length_squared() < 1e-10 {
                hold.correction = Vec3::ZERO;
            } else {
                reach(pose, leg, hold.correction);
            }
            let heel_and_toe = matches!(hold.anchor, Some((0, _))) && planted[2 * side + 1];
            let toe_now = pose[leg.toe];
            let wanted = if heel_and_toe {
                let at = hold.toe.unwrap_or(toe_now + hold.toe_offset);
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
        lock.apply(&mut pose, [true, false, true, false], &legs, &settings);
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
            lock.apply(&mut pose, [true, false, true, false], &legs, &settings);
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
        lock.apply(&mut pose, [true; 4], &LEGS, &settings);
        // The network turns the left foot about its ankle, 0.1 rad a frame.
        for f in 1..=4 {
            let turn = glam::Quat::from_rotation_y(0.1 * f as f32);
            let mut pose = first.clone();
            pose[3] = pose[2] + turn * (first[3] - first[2]);
            lock.apply(&mut pose, [true; 4], &LEGS, &settings);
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
        lock.apply(&mut pose, [true, false, true, true], &LEGS, &settings);
        let gap = (pose[3] - turned[3]).length();
        let held = (first[3] - turned[3]).length();
        assert!(gap > 0.5 * held && gap < held, "fading: {gap} of {held}");
        for _ in 0..60 {
            pose = turned.clone();
            lock.apply(&mut pose, [true, false, true, true], &LEGS, &settings);
        }
        assert!((pose[3] - turned[3]).length() < 1e-4);
    }

    #[test]
    fn a_lifted_foot_fades_back_to_the_prediction() {
        let settings = FootLockSettings::default();
        let mut lock = FootLock::default();
        let legs = LEGS;
        let first = leg_pose();
        let mut pose = first.clone();
        lock.apply(&mut pose, [true; 4], &legs, &settings);
        let slid: Vec<Vec3> = first
            .iter()
            .map(|&p| p + Vec3::new(0.0, 0.0, 0.06))
            .collect();
        let mut pose = slid.clone();
        lock.apply(&mut pose, [true; 4], &legs, &settings);
        // Held: 6 cm behind the prediction.
        assert!(((slid[2] - pose[2]).z - 0.06).abs() < 1e-4);
        // Lifted: the correction shrinks by 1/6 each frame: 5 cm, then 4.17 cm.
        let mut pose = slid.clone();
        lock.apply(&mut pose, [false; 4], &legs, &settings);
        assert!(
            ((slid[2] - pose[2]).z - 0.05).abs() < 2e-3,
            "{:?}",
            slid[2] - pose[2]
        );
        for _ in 0..60 {
            let mut p = slid.clone();
            lock.apply(&mut p, [false; 4], &legs, &settings);
            pose = p;
        }
        assert!((pose[2] - slid[2]).length() < 1e-4, "gone after a second");
    }

    #[test]
    fn a_lock_too_far_from_the_prediction_is_let_go() {
        let settings = FootLockSettings::default();
        let mut lock = FootLock::default();
        let legs = LEGS;
        let first = leg_pose();
        let mut pose = first.clone();
        lock.apply(&mut pose, [true, false, false, false], &legs, &settings);
        // The network puts the foot 30 cm away (over max_slip_m = 20 cm): not held there.
        let far: Vec<Vec3> = first
            .iter()
            .map(|&p| p + Vec3::new(0.3, 0.0, 0.0))
            .collect();
        let mut pose = far.clone();
        lock.apply(&mut pose, [true, false, false, false], &legs, &settings);
        assert!((pose[2] - far[2]).length() < 1e-4, "{:?}", pose[2] - far[2]);
    }
}
