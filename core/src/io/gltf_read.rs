//! Reading skinned animation from glTF (`.glb`, or `.gltf` with its `.bin` files) as a
//! clip: the first skin's joints are the skeleton and the first animation (linear, step and
//! cubic-spline keys) moves them; [`crate::io::node_skeleton`] makes the clip.

use std::path::Path;

use glam::{Quat, Vec3};
use gltf::animation::Interpolation;
use gltf::animation::util::ReadOutputs;

use crate::io::node_skeleton::{Local, NodeJoint, build_clip, key_rate};
use crate::rig::clip::Clip;

/// Why a glTF file gives no clip; each names the part of the file (a JSON path).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum GltfError {
    /// Not glTF, or glTF the reader refuses (the parser's message, with its JSON path).
    #[error("not a valid glTF file: {0}")]
    Parse(String),
    /// A buffer the file points at cannot be had.
    #[error("buffers[{index}]: {message}")]
    Buffer {
        /// The buffer.
        index: usize,
        /// What is wrong.
        message: String,
    },
    /// No skin: nothing says which nodes are the skeleton.
    #[error("no skin: Ringside reads skinned animation (a skin's joints are the skeleton)")]
    NoSkin,
    /// No animation.
    #[error("no animation: the file holds a skeleton but no motion")]
    NoAnimation,
    /// Something in a named part of the file that the reader cannot take.
    #[error("{field}: {message}")]
    Field {
        /// The part, as a JSON path (`skins[0].joints`, `nodes[3].scale`).
        field: String,
        /// What is wrong.
        message: String,
    },
}

fn field(field: impl Into<String>, message: impl Into<String>) -> GltfError {
    GltfError::Field {
        field: field.into(),
        message: message.into(),
    }
}

/// A node's local transform, or what is wrong with it, naming the node.
fn local_of(node: &gltf::Node<'_>) -> Result<Local, GltfError> {
    let (t, r, s) = node.transform().decomposed();
    Local::checked(Vec3::from(t), Quat::from_array(r), Vec3::from(s)).map_err(|message| {
        field(
            format!("nodes[{}]", node.index()),
            format!("`{}`: {message}", node.name().unwrap_or("")),
        )
    })
}

/// One animated property of one joint, keyed.
struct Track {
    times: Vec<f32>,
    /// Per key: 3 (translation) or 4 (rotation) values; cubic splines hold in-tangent,
    /// value and out-tangent per key.
    values: Vec<f32>,
    width: usize,
    interpolation: Interpolation,
}

impl Track {
    /// The value at `t` (clamped to the keys).
    fn sample(&self, t: f32, out: &mut [f32]) {
        let n = self.times.len();
        let w = self.width;
        let cubic = self.interpolation == Interpolation::CubicSpline;
        let value = |k: usize, part: usize| {
            let at = if cubic { (3 * k + part) * w } else { k * w };
            &self.values[at..at + w]
        };
        let (k, u) = match self.times.partition_point(|&x| x <= t) {
            0 => (0, 0.0),
            i if i >= n => (n - 1, 0.0),
            i => {
                let (t0, t1) = (self.times[i - 1], self.times[i]);
                (i - 1, if t1 > t0 { (t - t0) / (t1 - t0) } else { 0.0 })
            }
        };
        // Part 1 of a cubic-spline key is its value (0 and 2 its tangents).
        let v0 = value(k, 1);
        if u == 0.0 || self.interpolation == Interpolation::Step || k + 1 >= n {
            out.copy_from_slice(v0);
            return;
        }
        let v1 = value(k + 1, 1);
        match self.interpolation {
            Interpolation::CubicSpline => {
                let dt = self.times[k + 1] - self.times[k];
                let (b0, a1) = (value(k, 2), value(k + 1, 0));
                let (u2, u3) = (u * u, u * u * u);
                for i in 0..w {
                    out[i] = (2.0 * u3 - 3.0 * u2 + 1.0) * v0[i]
                        + (u3 - 2.0 * u2 + u) * dt * b0[i]
                        + (-2.0 * u3 + 3.0 * u2) * v1[i]
                        + (u3 - u2) * dt * a1[i];
                }
            }
            _ if w == 4 => {
                let q = Quat::from_slice(v0).slerp(Quat::from_slice(v1), u);
                out.copy_from_slice(&q.to_array());
            }
            _ => {
                for i in 0..w {
                    out[i] = v0[i] + (v1[i] - v0[i]) * u;
                }
            }
        }
    }
}

/// Checks what the accessor reader takes on trust (it asserts sizes and adds offsets
/// unchecked): one or more elements of `dims` made of one of `types`, not sparse, a stride
/// that holds an element, all within its buffer view, the view within its buffer.
fn check_accessor(
    accessor: &gltf::Accessor<'_>,
    path: &str,
    dims: gltf::accessor::Dimensions,
    types: &[gltf::accessor::DataType],
    buffers: &[Vec<u8>],
) -> Result<(), GltfError> {
    let at = format!("{path} (accessors[{}])", accessor.index());
    if accessor.dimensions() != dims || !types.contains(&accessor.data_type()) {
        return Err(field(
            at,
            format!(
                "{:?} of {:?}, expected {dims:?} of {types:?}",
                accessor.dimensions(),
                accessor.data_type()
            ),
        ));
    }
    if accessor.sparse().is_some() {
        return Err(field(at, "sparse accessors are not read"));
    }
    let view = accessor
        .view()
        .ok_or_else(|| field(&at, "no buffer view"))?;
    let data = buffers.get(view.buffer().index()).map_or(0, Vec::len);
    if view
        .offset()
        .checked_add(view.length())
        .is_none_or(|end| end > data)
    {
        return Err(field(
            format!("bufferViews[{}]", view.index()),
            format!(
                "bytes {} + {} of a {data}-byte buffer",
                view.offset(),
                view.length()
            ),
        ));
    }
    let size = accessor.size();
    let stride = view.stride().unwrap_or(size);
    let end = (accessor.count().checked_sub(1))
        .and_then(|n| n.checked_mul(stride))
        .and_then(|n| n.checked_add(size))
        .and_then(|n| n.checked_add(accessor.offset()));
    match end {
        _ if stride < size => Err(field(at, format!("stride {stride} < element size {size}"))),
        None => Err(field(at, format!("{} elements", accessor.count()))),
        Some(end) if end > view.length() => Err(field(
            at,
            format!("reaches byte {end} of a {}-byte buffer view", view.length()),
        )),
        Some(_) => Ok(()),
    }
}

/// The file's buffers: the GLB's binary chunk, files beside a `.gltf`.
fn buffers(
    doc: &gltf::Document,
    blob: Option<Vec<u8>>,
    base: &Path,
) -> Result<Vec<Vec<u8>>, GltfError> {
    let mut blob = blob;
    doc.buffers()
        .map(|b| {
            let data = match b.source() {
                gltf::buffer::Source::Bin => blob.take().ok_or_else(|| GltfError::Buffer {
                    index: b.index(),
                    message: "the binary chunk is missing".into(),
                })?,
                gltf::buffer::Source::Uri(uri) if uri.starts_with("data:") => {
                    return Err(GltfError::Buffer {
                        index: b.index(),
                        message:
                            "an embedded data URI; save the file as .glb or with a separate .bin"
                                .into(),
                    });
                }
                gltf::buffer::Source::Uri(uri) => {
                    let path = base.join(uri);
                    crate::io::regular_file::regular_file(&path)
                        .and_then(|()| std::fs::read(&path))
                        .map_err(|e| GltfError::Buffer {
                            index: b.index(),
                            message: format!("{}: {e}", path.display()),
                        })?
                }
            };
            if data.len() < b.length() {
                return Err(GltfError::Buffer {
                    index: b.index(),
                    message: format!("{} bytes, the file says {}", data.len(), b.length()),
                });
            }
            Ok(data)
        })
        .collect()
}

/// The skeleton of the first skin: its joints parents before children (depth first from
/// the one root), each joint's parent joint, and the static nodes between them folded
/// into `above`.
struct SkinTree {
    order: Vec<usize>,
    /// Per node: the parent joint, for the skin's joints.
    joint_parent: Vec<Option<usize>>,
    /// Per node: the static nodes between a joint and its parent joint (or the scene).
    above: Vec<Local>,
    /// Per node: whether it is one of the skin's joints.
    in_skin: Vec<bool>,
}

impl SkinTree {
    fn read(
        doc: &gltf::Document,
        nodes: &[gltf::Node<'_>],
        warnings: &mut Vec<String>,
    ) -> Result<Self, GltfError> {
        let mut node_parent = vec![None; nodes.len()];
        for n in nodes {
            for c in n.children() {
                node_parent[c.index()] = Some(n.index());
            }
        }
        let skin = doc.skins().next().ok_or(GltfError::NoSkin)?;
        if doc.skins().len() > 1 {
            warnings.push(format!(
                "{} skins; the first (`{}`) is the skeleton",
                doc.skins().len(),
                skin.name().unwrap_or("")
            ));
        }
        let mut in_skin = vec![false; nodes.len()];
        for j in skin.joints() {
            in_skin[j.index()] = true;
        }
        let mut joint_parent = vec![None; nodes.len()];
        let mut above = vec![Local::IDENTITY; nodes.len()];
        for j in skin.joints() {
            let mut chain = Local::IDENTITY;
            let mut at = node_parent[j.index()];
            while let Some(p) = at {
                if in_skin[p] {
                    joint_parent[j.index()] = Some(p);
                    break;
                }
                chain = local_of(&nodes[p])?.then(chain);
                at = node_parent[p];
            }
            above[j.index()] = chain;
        }
        let roots: Vec<usize> = skin
            .joints()
            .map(|j| j.index())
            .filter(|&j| joint_parent[j].is_none())
            .collect();
        let joints_field = format!("skins[{}].joints", skin.index());
        let root = match roots[..] {
            [r] => r,
            [] => return Err(field(joints_field, "no joints")),
            _ => {
                return Err(field(
                    joints_field,
                    format!("{} root joints; a skeleton has one", roots.len()),
                ));
            }
        };
        let mut order = Vec::new();
        let mut stack = vec![root];
        while let Some(j) = stack.pop() {
            order.push(j);
            let mut kids: Vec<usize> = skin
                .joints()
                .map(|c| c.index())
                .filter(|&c| joint_parent[c] == Some(j))
                .collect();
            kids.reverse();
            stack.extend(kids);
        }
        Ok(Self {
            order,
            joint_parent,
            above,
            in_skin,
        })
    }

    /// The joints in `order`, named after their nodes (`node{i}` where a node has no name).
    fn joints(&self, nodes: &[gltf::Node<'_>]) -> Result<Vec<NodeJoint>, GltfError> {
        let mut at = vec![0; nodes.len()];
        let mut joints = Vec::with_capacity(self.order.len());
        for (i, &j) in self.order.iter().enumerate() {
            at[j] = i;
            let rest = local_of(&nodes[j])?;
            joints.push(NodeJoint {
                name: nodes[j]
                    .name()
                    .map_or_else(|| format!("node{j}"), str::to_owned),
                parent: self.joint_parent[j].map(|p| at[p]),
                above: self.above[j],
                rest,
                rest_orientation: self.above[j].then(rest).rotation,
            });
        }
        Ok(joints)
    }
}

/// The tracks of one animation, per node: translation and rotation.
struct Tracks {
    translation: Vec<Option<Track>>,
    rotation: Vec<Option<Track>>,
}

/// What one channel gives.
enum ChannelRead {
    Translation(usize, Track),
    Rotation(usize, Track),
    /// Left out, with why (a note), or nothing to say (morph weights, unit scales).
    Left(Option<String>),
}

impl Tracks {
    /// Reads every channel of `animation` (checked before the accessor reader sees it);
    /// a warning names the channels left out.
    fn read(
        doc: &gltf::Document,
        animation: &gltf::Animation<'_>,
        nodes: &[gltf::Node<'_>],
        in_skin: &[bool],
        buffers: &[Vec<u8>],
        warnings: &mut Vec<String>,
    ) -> Result<Self, GltfError> {
        let mut out = Self {
            translation: (0..nodes.len()).map(|_| None).collect(),
            rotation: (0..nodes.len()).map(|_| None).collect(),
        };
        let mut ignored = Vec::new();
        for (c, channel) in animation.channels().enumerate() {
            match read_channel(doc, animation, c, &channel, nodes, in_skin, buffers)? {
                ChannelRead::Translation(node, track) => out.translation[node] = Some(track),
                ChannelRead::Rotation(node, track) => out.rotation[node] = Some(track),
                ChannelRead::Left(note) => ignored.extend(note),
            }
        }
        if !ignored.is_empty() {
            warnings.push(format!("animation left out: {}", ignored.join(", ")));
        }
        Ok(out)
    }
}

/// Channel `c` of `animation`: its target checked (the parser checks everything but a
/// channel's target, and its node and path would panic on a bad one), its accessors
/// checked, its keys read and checked.
fn read_channel(
    doc: &gltf::Document,
    animation: &gltf::Animation<'_>,
    c: usize,
    channel: &gltf::animation::Channel<'_>,
    nodes: &[gltf::Node<'_>],
    in_skin: &[bool],
    buffers: &[Vec<u8>],
) -> Result<ChannelRead, GltfError> {
    use gltf::accessor::{DataType as T, Dimensions as D};
    let path = format!("animations[{}].channels[{c}]", animation.index());
    let target = &doc.as_json().animations[animation.index()].channels[c].target;
    if target.node.value() >= nodes.len() {
        return Err(field(
            format!("{path}.target.node"),
            format!("node {} of {}", target.node.value(), nodes.len()),
        ));
    }
    if !matches!(target.path, gltf::json::validation::Checked::Valid(_)) {
        return Err(field(
            format!("{path}.target.path"),
            "not translation, rotation, scale or weights",
        ));
    }
    let node = channel.target().node().index();
    let sampler = channel.sampler();
    check_accessor(
        &sampler.input(),
        &format!("{path}.input"),
        D::Scalar,
        &[T::F32],
        buffers,
    )?;
    let (dims, types): (D, &[T]) = match channel.target().property() {
        gltf::animation::Property::Translation | gltf::animation::Property::Scale => {
            (D::Vec3, &[T::F32])
        }
        gltf::animation::Property::Rotation => (D::Vec4, &[T::F32, T::I8, T::U8, T::I16, T::U16]),
        gltf::animation::Property::MorphTargetWeights => return Ok(ChannelRead::Left(None)),
    };
    check_accessor(
        &sampler.output(),
        &format!("{path}.output"),
        dims,
        types,
        buffers,
    )?;
    let reader = channel.reader(|b| buffers.get(b.index()).map(Vec::as_slice));
    let times: Vec<f32> = reader
        .read_inputs()
        .ok_or_else(|| field(&path, "its sampler's input cannot be read"))?
        .collect();
    if times.iter().any(|t| !t.is_finite()) || times.windows(2).any(|w| w[1] < w[0]) {
        return Err(field(&path, "key times are not finite and increasing"));
    }
    let outputs = reader
        .read_outputs()
        .ok_or_else(|| field(&path, "its sampler's output cannot be read"))?;
    let interpolation = sampler.interpolation();
    let name = nodes[node].name().unwrap_or("");
    let (values, width): (Vec<f32>, usize) = match outputs {
        ReadOutputs::Translations(v) => (v.flatten().collect(), 3),
        ReadOutputs::Rotations(v) => (v.into_f32().flatten().collect(), 4),
        ReadOutputs::Scales(s) => {
            let scaled = in_skin[node] && s.flatten().any(|v| (v - 1.0).abs() > 1e-3);
            return Ok(ChannelRead::Left(
                scaled.then(|| format!("{path} (scale of `{name}`)")),
            ));
        }
        ReadOutputs::MorphTargetWeights(_) => return Ok(ChannelRead::Left(None)),
    };
    if !in_skin[node] {
        return Ok(ChannelRead::Left(Some(format!(
            "{path} (node `{name}`, not a joint)"
        ))));
    }
    let per_key = if interpolation == Interpolation::CubicSpline {
        3
    } else {
        1
    };
    if times.is_empty() || values.len() != times.len() * width * per_key {
        return Err(field(
            &path,
            format!(
                "{} keys but {} values",
                times.len(),
                values.len() / width.max(1)
            ),
        ));
    }
    if values.iter().any(|v| !v.is_finite()) {
        return Err(field(&path, "a key value is not a finite number"));
    }
    let track = Track {
        times,
        values,
        width,
        interpolation,
    };
    Ok(if width == 3 {
        ChannelRead::Translation(node, track)
    } else {
        ChannelRead::Rotation(node, track)
    })
}

/// Reads a glTF file (`bytes`; `base` is the folder its `.bin` files are in) as a clip,
/// with notes of what was left out.
pub fn read_gltf(bytes: &[u8], base: &Path) -> Result<(Clip, Vec<String>), GltfError> {
    let gltf::Gltf {
        document: doc,
        blob,
    } = gltf::Gltf::from_slice(bytes).map_err(|e| GltfError::Parse(e.to_string()))?;
    let buffers = buffers(&doc, blob, base)?;
    let mut warnings = Vec::new();
    let nodes: Vec<gltf::Node<'_>> = doc.nodes().collect();
    let tree = SkinTree::read(&doc, &nodes, &mut warnings)?;
    let animation = doc.animations().next().ok_or(GltfError::NoAnimation)?;
    if doc.animations().len() > 1 {
        warnings.push(format!(
            "{} animations; the first (`{}`) is read",
            doc.animations().len(),
            animation.name().unwrap_or("")
        ));
    }
    let tracks = Tracks::read(
        &doc,
        &animation,
        &nodes,
        &tree.in_skin,
        &buffers,
        &mut warnings,
    )?;
    let animation_field = format!("animations[{}]", animation.index());
    let times = tracks
        .translation
        .iter()
        .chain(&tracks.rotation)
        .flatten()
        .map(|t| t.times.as_slice());
    let (start, fps, frames) = key_rate(times).map_err(|m| field(&animation_field, m))?;
    let joints = tree.joints(&nodes)?;
    let mut v = [0.0_f32; 4];
    let (clip, notes) = build_clip(&joints, start, fps, frames, |i, t| {
        let j = tree.order[i];
        let p = tracks.translation[j].as_ref().map(|track| {
            track.sample(t, &mut v[..3]);
            Vec3::from_slice(&v[..3])
        });
        let q = tracks.rotation[j].as_ref().map(|track| {
            track.sample(t, &mut v);
            Quat::from_array(v)
        });
        (p, q)
    });
    warnings.extend(notes);
    Ok((clip, warnings))
}
