//! read -> write -> read gives the same clip: every real BVH and a generated one.

use glam::{Quat, Vec3};
use ringside_core::Clip;
use ringside_core::io::bvh_read::parse_bvh;
use ringside_core::io::bvh_write::bvh_string;
use ringside_core::kinematics::fk;
use ringside_tests::mocap_dir;

fn round_trip(clip: &Clip) -> Clip {
    let text = bvh_string(clip);
    let (back, _) = parse_bvh(text.as_bytes()).expect("re-read").to_clip();
    back
}

/// Angle of the rotation taking `p` to `q`, computed without acos's loss near 1.
fn rotation_angle(p: Quat, q: Quat) -> f32 {
    let d = p.inverse() * q;
    2.0 * d.xyz().length().atan2(d.w.abs())
}

/// Largest rotation difference in radians and position difference in clip units.
fn difference(a: &Clip, b: &Clip) -> (f32, f32) {
    assert_eq!(a.frame_count(), b.frame_count());
    assert_eq!(
        a.skeleton.names().collect::<Vec<_>>(),
        b.skeleton.names().collect::<Vec<_>>()
    );
    let angle = a
        .rotations
        .iter()
        .zip(&b.rotations)
        .map(|(p, q)| rotation_angle(*p, *q))
        .fold(0.0_f32, f32::max);
    let pa = fk::world_positions(a);
    let pb = fk::world_positions(b);
    let pos = pa
        .iter()
        .zip(&pb)
        .map(|(p, q)| (*p - *q).length())
        .fold(0.0_f32, f32::max);
    (angle, pos)
}

#[test]
fn every_real_bvh_survives_a_round_trip() {
    let Some(dir) = mocap_dir("every_real_bvh_survives_a_round_trip") else {
        return;
    };
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .collect();
    files.sort();
    let mut n = 0;
    for path in files
        .iter()
        .filter(|p| p.extension().is_some_and(|e| e == "bvh"))
    {
        let (clip, _) = parse_bvh(&std::fs::read(path).unwrap()).unwrap().to_clip();
        let back = round_trip(&clip);
        let (angle, pos) = difference(&clip, &back);
        let height = ringside_core::io::normalize::rest_height(&clip) as f32;
        println!(
            "{}: rotation {angle:e} rad, position {pos:e} units",
            path.display()
        );
        assert!(angle < 1e-4, "{}", path.display());
        // 1e-4 of the body height (units differ per file).
        assert!(pos < 1e-4 * height, "{}", path.display());
        for (a, b) in clip.skeleton.joints.iter().zip(&back.skeleton.joints) {
            assert!((a.offset - b.offset).length() < 1e-4);
            assert_eq!(a.channels, b.channels);
        }
        n += 1;
    }
    assert_eq!(n, 5);
}

#[test]
fn a_generated_clip_with_every_rotation_order_survives_a_round_trip() {
    use ringside_core::{Channel as C, Joint, Skeleton};
    let orders = [
        [C::Xrotation, C::Yrotation, C::Zrotation],
        [C::Xrotation, C::Zrotation, C::Yrotation],
        [C::Yrotation, C::Xrotation, C::Zrotation],
        [C::Yrotation, C::Zrotation, C::Xrotation],
        [C::Zrotation, C::Xrotation, C::Yrotation],
        [C::Zrotation, C::Yrotation, C::Xrotation],
    ];
    let mut joints = vec![Joint {
        name: "Hips".into(),
        parent: None,
        offset: Vec3::new(1.0, 2.0, 3.0),
        channels: vec![
            C::Xposition,
            C::Yposition,
            C::Zposition,
            C::Zrotation,
            C::Xrotation,
            C::Yrotation,
        ],
        end_site: None,
    }];
    for (i, order) in orders.iter().enumerate() {
        joints.push(Joint {
            name: format!("j{i}"),
            parent: Some(i),
            offset: Vec3::new(0.0, 10.0, 0.5 * i as f32),
            // 6 channels on a non-root joint, as some exporters write.
            channels: [C::Xposition, C::Yposition, C::Zposition]
                .into_iter()
                .chain(*order)
                .collect(),
            end_site: (i == 5).then_some(Vec3::new(0.0, 3.0, 0.0)),
        });
    }
    let skeleton = Skeleton { joints };
    let frames = 50;
    let mut rotations = Vec::new();
    let mut root_positions = Vec::new();
    for f in 0..frames {
        let t = f as f32 * 0.37;
        for j in 0..skeleton.len() {
            let s = j as f32 + 1.0;
            rotations.push(Quat::from_euler(
                glam::EulerRot::YXZ,
                (t * s).sin() * 2.5,
                (t * 0.7 + s).cos() * 1.4,
                t * s * 0.3,
            ));
        }
        root_positions.push(Vec3::new(t.sin(), 1.0 + t, -t));
    }
    let clip = Clip {
        skeleton,
        frame_time_s: 1.0 / 60.0,
        rotations,
        root_positions,
    };
    let back = round_trip(&clip);
    let (angle, pos) = difference(&clip, &back);
    println!("generated: rotation {angle:e} rad, position {pos:e}");
    assert!(angle < 1e-4);
    assert!(pos < 1e-3);
    // A second trip does not drift further.
    let (angle2, pos2) = difference(&back, &round_trip(&back));
    assert!(angle2 < 1e-4 && pos2 < 1e-3, "{angle2} {pos2}");
}

/// A skeleton whose joints are not in depth-first order (the last joint hangs from the
/// first child, as a wrist added at a forearm's End Site does): the file lists the
/// hierarchy depth first, and the motion must follow it. Every joint lands within 1e-4
/// units of where the clip puts it and keeps its rotation within 1e-4 rad (the rotations
/// were written to the wrong joints before).
#[test]
fn a_clip_whose_joints_are_not_depth_first_survives_a_round_trip() {
    use ringside_core::{Channel as C, Joint, Skeleton};
    let joint = |name: &str, parent: Option<usize>, offset: Vec3| Joint {
        name: name.into(),
        parent,
        offset,
        channels: if parent.is_none() {
            vec![
                C::Xposition,
                C::Yposition,
                C::Zposition,
                C::Zrotation,
                C::Xrotation,
                C::Yrotation,
            ]
        } else {
            vec![C::Zrotation, C::Xrotation, C::Yrotation]
        },
        end_site: None,
    };
    // root -> a -> b, root -> c, and d under a, listed last.
    let skeleton = Skeleton {
        joints: vec![
            joint("root", None, Vec3::ZERO),
            joint("a", Some(0), Vec3::new(0.0, 10.0, 0.0)),
            joint("b", Some(1), Vec3::new(0.0, 10.0, 0.0)),
            joint("c", Some(0), Vec3::new(5.0, 0.0, 0.0)),
            joint("d", Some(1), Vec3::new(3.0, 0.0, 2.0)),
        ],
    };
    let frames = 4;
    let rotations: Vec<Quat> = (0..frames * skeleton.len())
        .map(|i| Quat::from_euler(glam::EulerRot::YXZ, 0.3 * i as f32, 0.2, -0.1 * i as f32))
        .collect();
    let clip = Clip {
        root_positions: vec![Vec3::new(1.0, 2.0, 3.0); frames],
        frame_time_s: 1.0 / 60.0,
        rotations,
        skeleton,
    };
    let back = round_trip(&clip);
    // The file lists d after a's other child b: compare joints by name.
    let want = fk::world_positions(&clip);
    let got = fk::world_positions(&back);
    let n = clip.skeleton.len();
    let (mut worst, mut worst_angle) = (0.0_f32, 0.0_f32);
    for f in 0..frames {
        for (j, name) in clip.skeleton.names().enumerate() {
            let k = back.skeleton.index_of(name).expect("every joint written");
            worst = worst.max((want[f * n + j] - got[f * n + k]).length());
            let angle = rotation_angle(clip.rotations[f * n + j], back.rotations[f * n + k]);
            worst_angle = worst_angle.max(angle);
        }
    }
    assert!(worst < 1e-4, "joints off by {worst}");
    assert!(worst_angle < 1e-4, "rotations off by {worst_angle} rad");
}
