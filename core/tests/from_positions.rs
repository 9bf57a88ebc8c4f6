//! Joint rotations from joint positions: FK of the solved rotations gives the positions
//! back, on every frame of the shipped sample take, without quaternion flips.

use std::path::Path;

use ringside_core::kinematics::fk::{Pose, pose_from_locals, world_positions};
use ringside_core::kinematics::from_positions::locals_from_positions;
use ringside_core::{LoadOptions, load_capture};

#[test]
fn fk_of_the_solved_rotations_gives_every_joint_back_within_a_millimetre() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../sample_data/sparring_2min.bvh");
    let clip = load_capture(&path, &LoadOptions::default())
        .expect("the sample loads")
        .clip;
    let n = clip.joint_count();
    let positions = world_positions(&clip);
    let mut locals = Vec::new();
    let mut previous: Option<Vec<glam::Quat>> = None;
    let mut pose = Pose::default();
    let (mut worst_m, mut worst_turn) = (0.0_f32, 0.0_f32);
    for f in 0..clip.frame_count() {
        let target = &positions[f * n..(f + 1) * n];
        let root = locals_from_positions(&clip.skeleton, target, previous.as_deref(), &mut locals);
        pose_from_locals(&clip, &locals, root, &mut pose);
        for (a, b) in pose.world_positions.iter().zip(target) {
            worst_m = worst_m.max((*a - *b).length());
        }
        if let Some(p) = &previous {
            for (q, r) in locals.iter().zip(p) {
                assert!(q.dot(*r) >= 0.0, "frame {f}: a quaternion changed sign");
                worst_turn = worst_turn.max(q.angle_between(*r));
            }
        }
        previous = Some(locals.clone());
    }
    println!(
        "{} frames: worst joint {:.3} mm off, largest local turn between frames {:.1} deg",
        clip.frame_count(),
        worst_m * 1000.0,
        worst_turn.to_degrees()
    );
    assert!(worst_m < 1e-3, "{worst_m} m");
    // 60 Hz boxing: no joint turns by half a turn between two frames (a flip would).
    assert!(worst_turn < std::f32::consts::FRAC_PI_2, "{worst_turn} rad");
}
