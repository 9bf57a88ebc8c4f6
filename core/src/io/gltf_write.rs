//! A clip as binary glTF (`.glb`) for game engines and DCC tools: the skeleton as a skin
//! (one node per joint at its rest offset, end sites as leaf nodes, inverse bind matrices
//! of the rest pose) and the motion as one animation (the root's translation and every
//! joint's rotation at each frame, linear). Metres, +Y up, as the clip itself.

use glam::{Mat4, Vec3};
use gltf::json;
use json::validation::{Checked, USize64};
use json::{Index, accessor, animation, buffer};

use crate::rig::clip::Clip;

/// A growing binary chunk with one buffer view and accessor per array written into it.
struct Binary {
    root: json::Root,
    bin: Vec<u8>,
}

impl Binary {
    /// Appends `values` (f32, `kind` elements of `width` each) as a buffer view and an
    /// accessor; `bounds` adds the per-component min and max (animation inputs need them).
    fn accessor(
        &mut self,
        values: &[f32],
        kind: accessor::Type,
        width: usize,
        bounds: bool,
    ) -> Index<json::Accessor> {
        let offset = self.bin.len();
        self.bin.extend(values.iter().flat_map(|v| v.to_le_bytes()));
        let view = self.root.push(buffer::View {
            buffer: Index::new(0),
            byte_length: USize64::from(values.len() * 4),
            byte_offset: Some(USize64::from(offset)),
            byte_stride: None,
            name: None,
            target: None,
            extensions: None,
            extras: json::Extras::default(),
        });
        let (min, max) = if bounds {
            let fold = |f: fn(f32, f32) -> f32, start: f32| {
                let v: Vec<f32> = (0..width)
                    .map(|c| values.iter().skip(c).step_by(width).copied().fold(start, f))
                    .collect();
                Some(serde_json::json!(v))
            };
            (
                fold(f32::min, f32::INFINITY),
                fold(f32::max, f32::NEG_INFINITY),
            )
        } else {
            (None, None)
        };
        self.root.push(json::Accessor {
            buffer_view: Some(view),
            byte_offset: None,
            count: USize64::from(values.len() / width),
            component_type: Checked::Valid(accessor::GenericComponentType(
                accessor::ComponentType::F32,
            )),
            extensions: None,
            extras: json::Extras::default(),
            type_: Checked::Valid(kind),
            min,
            max,
            name: None,
            normalized: false,
            sparse: None,
        })
    }
}

/// Suffix of an end site's node name (`LeftHand_end`).
pub const END_SITE_SUFFIX: &str = "_end";

/// The clip as a `.glb` file named `name` (the scene's and animation's name).
#[must_use]
pub fn clip_to_glb(clip: &Clip, name: &str) -> Vec<u8> {
    let joints = clip.joint_count();
    let frames = clip.frame_count();
    let mut b = Binary {
        root: json::Root::default(),
        bin: Vec::new(),
    };
    b.root.asset.generator = Some(format!("ringside {}", env!("CARGO_PKG_VERSION")));
    // One node per joint (same index), then one per end site.
    let mut rest_world = vec![Vec3::ZERO; joints];
    for (j, joint) in clip.skeleton.joints.iter().enumerate() {
        // The root's rest translation is its offset; its animation moves it.
        let translation = joint.offset;
        rest_world[j] = joint.parent.map_or(Vec3::ZERO, |p| rest_world[p]) + translation;
        b.root.push(json::Node {
            name: Some(joint.name.clone()),
            translation: Some(translation.to_array()),
            ..json::Node::default()
        });
    }
    let mut children: Vec<Vec<Index<json::Node>>> = vec![Vec::new(); joints];
    let mut skin_joints: Vec<Index<json::Node>> = (0..joints as u32).map(Index::new).collect();
    let mut bind_world = rest_world.clone();
    for (j, joint) in clip.skeleton.joints.iter().enumerate() {
        if let Some(p) = joint.parent {
            children[p].push(Index::new(j as u32));
        }
        if let Some(end) = joint.end_site {
            let node = b.root.push(json::Node {
                name: Some(format!("{}{END_SITE_SUFFIX}", joint.name)),
                translation: Some(end.to_array()),
                ..json::Node::default()
            });
            children[j].push(node);
            skin_joints.push(node);
            bind_world.push(rest_world[j] + end);
        }
    }
    for (j, c) in children.into_iter().enumerate() {
        if !c.is_empty() {
            b.root.nodes[j].children = Some(c);
        }
    }
    // The skin: the rest pose (offsets, no rotation) is the bind pose.
    let inverse_bind: Vec<f32> = bind_world
        .iter()
        .flat_map(|p| Mat4::from_translation(-*p).to_cols_array())
        .collect();
    let ibm = b.accessor(&inverse_bind, accessor::Type::Mat4, 16, false);
    let roots: Vec<Index<json::Node>> = (0..joints)
        .filter(|&j| clip.skeleton.joints[j].parent.is_none())
        .map(|j| Index::new(j as u32))
        .collect();
    b.root.push(json::Skin {
        extensions: None,
        extras: json::Extras::default(),
        inverse_bind_matrices: Some(ibm),
        joints: skin_joints,
        name: Some(name.to_owned()),
        skeleton: roots.first().copied(),
    });
    // The animation: one time input, the roots' translations, every joint's rotation.
    let dt = clip.frame_time_s;
    let times: Vec<f32> = (0..frames).map(|f| (f as f64 * dt) as f32).collect();
    let input = b.accessor(&times, accessor::Type::Scalar, 1, true);
    let mut channels = Vec::new();
    let mut samplers = Vec::new();
    let mut channel = |node: usize, path, output| {
        let sampler = Index::push(
            &mut samplers,
            animation::Sampler {
                extensions: None,
                extras: json::Extras::default(),
                input,
                interpolation: Checked::Valid(animation::Interpolation::Linear),
                output,
            },
        );
        channels.push(animation::Channel {
            sampler,
            target: animation::Target {
                extensions: None,
                extras: json::Extras::default(),
                node: Index::new(node as u32),
                path: Checked::Valid(path),
            },
            extensions: None,
            extras: json::Extras::default(),
        });
    };
    for root in &roots {
        let root = root.value();
        let translation: Vec<f32> = if root == 0 {
            clip.root_positions
                .iter()
                .flat_map(Vec3::to_array)
                .collect()
        } else {
            let offset = clip.skeleton.joints[root].offset;
            (0..frames).flat_map(|_| offset.to_array()).collect()
        };
        let output = b.accessor(&translation, accessor::Type::Vec3, 3, false);
        channel(root, animation::Property::Translation, output);
    }
    for j in 0..joints {
        let rotations: Vec<f32> = (0..frames)
            .flat_map(|f| clip.rotations[f * joints + j].normalize().to_array())
            .collect();
        let output = b.accessor(&rotations, accessor::Type::Vec4, 4, false);
        channel(j, animation::Property::Rotation, output);
    }
    b.root.push(json::Animation {
        extensions: None,
        extras: json::Extras::default(),
        channels,
        name: Some(name.to_owned()),
        samplers,
    });
    let scene = b.root.push(json::Scene {
        extensions: None,
        extras: json::Extras::default(),
        name: Some(name.to_owned()),
        nodes: roots,
    });
    b.root.scene = Some(scene);
    b.root.push(json::Buffer {
        byte_length: USize64::from(b.bin.len()),
        name: None,
        uri: None,
        extensions: None,
        extras: json::Extras::default(),
    });
    // Writing JSON and GLB into memory has no failure: the JSON holds only numbers (a
    // non-finite one becomes null) and strings.
    let json = b.root.to_vec().expect("glTF JSON serializes into memory");
    gltf::binary::Glb {
        header: gltf::binary::Header {
            magic: *b"glTF",
            version: 2,
            length: 0,
        },
        json: json.into(),
        bin: Some(b.bin.into()),
    }
    .to_vec()
    .expect("a GLB writes into memory")
}
