//! Two-bone IK: reach, straight legs when out of reach, the pole side, no NaN.

use glam::Vec3;
use ringside_core::kinematics::ik::{aim, two_bone_ik};

#[test]
fn reachable_targets_are_met_with_bone_lengths_kept() {
    let root = Vec3::new(0.1, 0.9, 0.0);
    let (l1, l2) = (0.43, 0.44);
    for (i, target) in [
        Vec3::new(0.1, 0.2, 0.1),
        Vec3::new(0.4, 0.3, -0.2),
        Vec3::new(0.1, 0.8, 0.3),
        Vec3::new(-0.3, 0.6, 0.5),
    ]
    .into_iter()
    .enumerate()
    {
        let s = two_bone_ik(root, target, l1, l2, Vec3::Z);
        assert!(s.reached, "target {i}");
        assert!(
            (s.end - target).length() < 1e-3,
            "target {i}: {}",
            (s.end - target).length()
        );
        assert!(((s.mid - root).length() - l1).abs() < 1e-4);
        assert!(((s.end - s.mid).length() - l2).abs() < 1e-4);
        // The knee is on the pole side of the root-target line.
        let line = (target - root).normalize();
        let off = (s.mid - root) - line * (s.mid - root).dot(line);
        assert!(
            off.dot(Vec3::Z - line * Vec3::Z.dot(line)) >= 0.0,
            "target {i} bends away from the pole"
        );
    }
}

#[test]
fn unreachable_targets_give_a_straight_chain_towards_them() {
    let root = Vec3::ZERO;
    let target = Vec3::new(0.0, -2.0, 0.5);
    let s = two_bone_ik(root, target, 0.4, 0.4, Vec3::Z);
    assert!(!s.reached);
    let dir = target.normalize();
    assert!((s.mid - dir * 0.4).length() < 1e-5);
    assert!((s.end - dir * 0.8).length() < 1e-5);
}

#[test]
fn degenerate_inputs_stay_finite() {
    let root = Vec3::new(1.0, 1.0, 1.0);
    for (target, pole, l1, l2) in [
        (root, Vec3::Z, 0.4, 0.4),                 // target on the hip
        (root, Vec3::ZERO, 0.4, 0.3),              // and no pole
        (root + Vec3::Y * 0.5, Vec3::Y, 0.4, 0.4), // pole along the chain
        (root + Vec3::X, Vec3::Z, 0.0, 0.0),       // zero lengths
    ] {
        let s = two_bone_ik(root, target, l1, l2, pole);
        assert!(
            s.mid.is_finite() && s.end.is_finite(),
            "{target:?} {pole:?}"
        );
        assert!(((s.mid - root).length() - l1).abs() < 1e-4);
    }
    let q = aim(Vec3::ZERO, Vec3::ZERO, Vec3::ZERO, Vec3::ZERO);
    assert!(q.is_finite());
}

#[test]
fn aim_matches_direction_and_roll() {
    let q = aim(Vec3::NEG_Y, Vec3::Z, Vec3::X, Vec3::Y);
    assert!((q * Vec3::NEG_Y - Vec3::X).length() < 1e-5);
    assert!((q * Vec3::Z - Vec3::Y).length() < 1e-5);
}
