//! Reading skeletal animation from binary FBX (7.x, as Blender, Maya, `MotionBuilder` and
//! Mixamo write it) as a clip: the `LimbNode` models are the skeleton (the largest tree of
//! them), their `Lcl Translation` / `Lcl Rotation` curves of the first animation stack move
//! them (Euler angles in each model's rotation order, pre- and post-rotations applied), the
//! file's up axis is turned to +Y; [`crate::io::node_skeleton`] makes the clip. The parser
//! is `fbxcel` (the binary format, its compressed arrays); the scene's meaning is read here.

use std::collections::HashMap;

use fbxcel::low::v7400::AttributeValue;
use fbxcel::tree::v7400::NodeHandle;
use glam::{EulerRot, Quat, Vec3};

use crate::io::node_skeleton::{Local, NodeJoint, build_clip, key_rate};
use crate::rig::clip::Clip;

/// FBX time units per second.
const TICKS_PER_SECOND: f64 = 46_186_158_000.0;

/// Why an FBX file gives no clip; each names the part of the file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum FbxError {
    /// Not binary FBX 7.x, or broken (the parser's message).
    #[error("not a binary FBX 7.x file: {0}")]
    Parse(String),
    /// No `LimbNode` models: nothing is a skeleton.
    #[error("no skeleton: no Model of type LimbNode")]
    NoSkeleton,
    /// No animation curves on the skeleton.
    #[error("no animation: no curve moves the skeleton's joints")]
    NoAnimation,
    /// Something in a named part of the file the reader cannot take.
    #[error("{field}: {message}")]
    Field {
        /// The part (`Objects/Model "Hips"`, `Connections`).
        field: String,
        /// What is wrong.
        message: String,
    },
}

fn field(field: impl Into<String>, message: impl Into<String>) -> FbxError {
    FbxError::Field {
        field: field.into(),
        message: message.into(),
    }
}

/// An attribute as a number, whatever its width.
fn number(v: &AttributeValue) -> Option<f64> {
    match v {
        AttributeValue::F64(x) => Some(*x),
        AttributeValue::F32(x) => Some(f64::from(*x)),
        AttributeValue::I64(x) => Some(*x as f64),
        AttributeValue::I32(x) => Some(f64::from(*x)),
        AttributeValue::I16(x) => Some(f64::from(*x)),
        _ => None,
    }
}

/// The `Properties70` of an object: name to its values (numbers only).
fn properties(node: NodeHandle<'_>) -> HashMap<String, Vec<f64>> {
    let mut out = HashMap::new();
    if let Some(p70) = node.first_child_by_name("Properties70") {
        for p in p70.children_by_name("P") {
            let a = p.attributes();
            if let Some(name) = a.first().and_then(AttributeValue::get_string) {
                out.insert(
                    name.to_owned(),
                    a.iter().skip(4).filter_map(number).collect(),
                );
            }
        }
    }
    out
}

/// An object's name: the part of `Name\0\x01Class` before the separator.
fn object_name(node: NodeHandle<'_>) -> String {
    let full = node
        .attributes()
        .get(1)
        .and_then(AttributeValue::get_string)
        .unwrap_or("");
    full.split("\u{0}\u{1}").next().unwrap_or("").to_owned()
}

fn vec3(props: &HashMap<String, Vec<f64>>, name: &str, default: Vec3) -> Vec3 {
    match props.get(name).map(Vec::as_slice) {
        Some([x, y, z, ..]) => Vec3::new(*x as f32, *y as f32, *z as f32),
        _ => default,
    }
}

/// A rotation from Euler angles in degrees, applied in FBX's `RotationOrder` (0 XYZ: X
/// first, then Y, then Z; 6, spheric, is read as XYZ).
fn euler(degrees: Vec3, order: i64) -> Quat {
    let [x, y, z] = degrees.to_array().map(f32::to_radians);
    // glam's EulerRot names the axes outermost first; FBX names the first applied first.
    match order {
        1 => Quat::from_euler(EulerRot::YZX, y, z, x),
        2 => Quat::from_euler(EulerRot::XZY, x, z, y),
        3 => Quat::from_euler(EulerRot::ZXY, z, x, y),
        4 => Quat::from_euler(EulerRot::YXZ, y, x, z),
        5 => Quat::from_euler(EulerRot::XYZ, x, y, z),
        _ => Quat::from_euler(EulerRot::ZYX, z, y, x),
    }
}

/// One animated axis: key times (seconds) and values.
type Curve = (Vec<f32>, Vec<f32>);

/// A model: its name, rest transform parts, and the curves moving it.
struct Model {
    name: String,
    is_limb: bool,
    translation: Vec3,
    rotation_deg: Vec3,
    scale: Vec3,
    order: i64,
    pre: Quat,
    post: Quat,
    /// Curves of `Lcl Translation` and `Lcl Rotation`, per axis: (times s, values).
    curves: [[Option<Curve>; 3]; 2],
}

impl Model {
    /// The local rotation of Euler angles `r` (degrees): pre-rotation, `r` in the model's
    /// order, inverse post-rotation.
    fn rotation(&self, r: Vec3) -> Quat {
        self.pre * euler(r, self.order) * self.post.inverse()
    }

    /// The local transform with translation `t` and Euler angles `r` (degrees).
    fn local(&self, t: Vec3, r: Vec3) -> Result<Local, String> {
        Local::checked(t, self.rotation(r), self.scale)
    }

    /// The value of curve `kind` (0 translation, 1 rotation) at `t`, rest values where an
    /// axis has no curve; `None` when no axis has one.
    fn animated(&self, kind: usize, t: f32) -> Option<Vec3> {
        let rest = if kind == 0 {
            self.translation
        } else {
            self.rotation_deg
        };
        if self.curves[kind].iter().all(Option::is_none) {
            return None;
        }
        let mut v = rest.to_array();
        for (axis, curve) in self.curves[kind].iter().enumerate() {
            if let Some((times, values)) = curve {
                v[axis] = sample(times, values, t);
            }
        }
        Some(Vec3::from_array(v))
    }
}

/// Linear interpolation of keys at `t`, clamped to the first and last.
fn sample(times: &[f32], values: &[f32], t: f32) -> f32 {
    match times.partition_point(|&x| x <= t) {
        0 => values[0],
        i if i >= times.len() => values[values.len() - 1],
        i => {
            let (t0, t1) = (times[i - 1], times[i]);
            let u = if t1 > t0 { (t - t0) / (t1 - t0) } else { 0.0 };
            values[i - 1] + (values[i] - values[i - 1]) * u
        }
    }
}

/// The rotation turning the file's up axis (`GlobalSettings` `UpAxis`, `UpAxisSign`) to +Y.
fn up_axis(root: NodeHandle<'_>) -> (Quat, String) {
    let props = root
        .first_child_by_name("GlobalSettings")
        .map(properties)
        .unwrap_or_default();
    let get = |name: &str, default: f64| {
        props
            .get(name)
            .and_then(|v| v.first().copied())
            .unwrap_or(default)
    };
    let axis = get("UpAxis", 1.0) as usize;
    let sign = if get("UpAxisSign", 1.0) < 0.0 {
        -1.0
    } else {
        1.0
    };
    let up = match axis {
        0 => Vec3::X,
        2 => Vec3::Z,
        _ => Vec3::Y,
    } * sign;
    let name = format!(
        "{}{}",
        if sign < 0.0 { "-" } else { "" },
        ["X", "Y", "Z"][axis.min(2)]
    );
    if up == Vec3::Y {
        (Quat::IDENTITY, "Y up (FBX GlobalSettings)".to_owned())
    } else {
        (
            Quat::from_rotation_arc(up, Vec3::Y),
            format!("{name} up (FBX GlobalSettings); turned to Y up"),
        )
    }
}

/// The scene's objects by id: the models in file order, the curve nodes and curves, the
/// animation stacks and layers, and the bind pose.
#[derive(Default)]
struct Objects {
    models: HashMap<i64, Model>,
    /// Model ids in file order: a joint's children are listed in it.
    model_order: Vec<i64>,
    curve_nodes: HashMap<i64, String>,
    curves: HashMap<i64, Curve>,
    stacks: Vec<i64>,
    layers: Vec<i64>,
    /// The bind pose: each model's world rotation at rest.
    bind: HashMap<i64, Quat>,
}

impl Objects {
    /// Reads the `Objects` node; warnings for what a model has that is left out.
    fn read(objects: NodeHandle<'_>, warnings: &mut Vec<String>) -> Result<Self, FbxError> {
        let mut out = Self::default();
        for node in objects.children() {
            let Some(id) = node.attributes().first().and_then(AttributeValue::get_i64) else {
                continue;
            };
            match node.name() {
                "Model" => {
                    out.model_order.push(id);
                    out.models.insert(id, model_of(node, warnings));
                }
                "AnimationCurveNode" => {
                    out.curve_nodes.insert(id, object_name(node));
                }
                "AnimationCurve" => {
                    out.curves.insert(id, curve_of(node, id)?);
                }
                "Pose"
                    if node
                        .attributes()
                        .get(2)
                        .and_then(AttributeValue::get_string)
                        == Some("BindPose") =>
                {
                    out.read_bind_pose(node);
                }
                "AnimationStack" => out.stacks.push(id),
                "AnimationLayer" => out.layers.push(id),
                _ => {}
            }
        }
        Ok(out)
    }

    /// Each pose node's world rotation, where its matrix is whole and finite.
    fn read_bind_pose(&mut self, node: NodeHandle<'_>) {
        for pose in node.children_by_name("PoseNode") {
            let model = pose
                .first_child_by_name("Node")
                .and_then(|n| n.attributes().first().and_then(AttributeValue::get_i64));
            let matrix = pose
                .first_child_by_name("Matrix")
                .and_then(|m| m.attributes().first().and_then(AttributeValue::get_arr_f64));
            if let (Some(model), Some(m)) = (model, matrix)
                && m.len() == 16
                && m.iter().all(|v| v.is_finite())
            {
                let cols: [f32; 16] = std::array::from_fn(|i| m[i] as f32);
                let (_, rotation, _) =
                    glam::Mat4::from_cols_array(&cols).to_scale_rotation_translation();
                if rotation.is_finite() {
                    self.bind.insert(model, rotation.normalize());
                }
            }
        }
    }

    /// Reads the `Connections`: returns each model's parent (a model, or the scene, 0), and
    /// hands each curve of the first stack's first layer (files with no stack: every curve)
    /// to the axis of the model property it moves.
    fn connect(&mut self, root: NodeHandle<'_>, warnings: &mut Vec<String>) -> HashMap<i64, i64> {
        let mut parent: HashMap<i64, i64> = HashMap::new();
        let mut layer_of_stack: HashMap<i64, i64> = HashMap::new();
        let mut node_layer: HashMap<i64, i64> = HashMap::new();
        let mut node_target: HashMap<i64, (i64, usize)> = HashMap::new();
        let mut curve_target: Vec<(i64, i64, usize)> = Vec::new();
        let connections = root.first_child_by_name("Connections");
        for c in connections.iter().flat_map(|c| c.children_by_name("C")) {
            let a = c.attributes();
            let (Some(kind), Some(child), Some(to)) = (
                a.first().and_then(AttributeValue::get_string),
                a.get(1).and_then(AttributeValue::get_i64),
                a.get(2).and_then(AttributeValue::get_i64),
            ) else {
                continue;
            };
            let property = a.get(3).and_then(AttributeValue::get_string).unwrap_or("");
            let model = |id: i64| self.models.contains_key(&id);
            match kind {
                // A model's parent is a model or the scene (0); skin clusters also take
                // the bones as children, which is not the hierarchy.
                "OO" if model(child) && (to == 0 || model(to)) => {
                    parent.insert(child, to);
                }
                "OO" if self.layers.contains(&child) && self.stacks.contains(&to) => {
                    layer_of_stack.entry(to).or_insert(child);
                }
                "OO" if self.curve_nodes.contains_key(&child) => {
                    node_layer.insert(child, to);
                }
                "OP" if self.curve_nodes.contains_key(&child) && model(to) => {
                    let kind = match property {
                        "Lcl Translation" => 0,
                        "Lcl Rotation" => 1,
                        _ => continue,
                    };
                    node_target.insert(child, (to, kind));
                }
                "OP" if self.curves.contains_key(&child) => {
                    let axis = match property {
                        "d|X" => 0,
                        "d|Y" => 1,
                        "d|Z" => 2,
                        _ => continue,
                    };
                    curve_target.push((child, to, axis));
                }
                _ => {}
            }
        }
        let layer = self
            .stacks
            .first()
            .and_then(|s| layer_of_stack.get(s))
            .copied();
        if self.stacks.len() > 1 {
            warnings.push(format!(
                "{} animation stacks; the first is read",
                self.stacks.len()
            ));
        }
        for (curve, curve_node, axis) in curve_target {
            let Some(&(model, kind)) = node_target.get(&curve_node) else {
                continue;
            };
            if layer.is_some() && node_layer.get(&curve_node) != layer.as_ref() {
                continue;
            }
            if let (Some(m), Some(c)) = (self.models.get_mut(&model), self.curves.remove(&curve)) {
                m.curves[kind][axis] = Some(c);
            }
        }
        parent
    }
}

/// A `Model` object: its rest transform parts (a warning for pivots a limb node has, which
/// are left out); its curves come with the connections.
fn model_of(node: NodeHandle<'_>, warnings: &mut Vec<String>) -> Model {
    let kind = node
        .attributes()
        .get(2)
        .and_then(AttributeValue::get_string)
        .unwrap_or("");
    let p = properties(node);
    let pivots = [
        "RotationOffset",
        "RotationPivot",
        "ScalingOffset",
        "ScalingPivot",
    ]
    .into_iter()
    .filter(|n| vec3(&p, n, Vec3::ZERO).length() > 1e-6)
    .collect::<Vec<_>>();
    let name = object_name(node);
    if !pivots.is_empty() && kind == "LimbNode" {
        warnings.push(format!(
            "Model `{name}`: {} left out (Ringside's joints rotate about their origin)",
            pivots.join(", ")
        ));
    }
    Model {
        name,
        is_limb: kind == "LimbNode",
        translation: vec3(&p, "Lcl Translation", Vec3::ZERO),
        rotation_deg: vec3(&p, "Lcl Rotation", Vec3::ZERO),
        scale: vec3(&p, "Lcl Scaling", Vec3::ONE),
        order: p
            .get("RotationOrder")
            .and_then(|v| v.first())
            .map_or(0, |&o| o as i64),
        pre: euler(vec3(&p, "PreRotation", Vec3::ZERO), 0),
        post: euler(vec3(&p, "PostRotation", Vec3::ZERO), 0),
        curves: Default::default(),
    }
}

/// An `AnimationCurve` object: its key times (seconds) and values, checked.
fn curve_of(node: NodeHandle<'_>, id: i64) -> Result<Curve, FbxError> {
    let times = node
        .first_child_by_name("KeyTime")
        .and_then(|k| k.attributes().first().and_then(AttributeValue::get_arr_i64));
    let values = node.first_child_by_name("KeyValueFloat").and_then(|k| {
        let a = k.attributes().first()?;
        a.get_arr_f32().map(<[f32]>::to_vec).or_else(|| {
            a.get_arr_f64()
                .map(|v| v.iter().map(|&x| x as f32).collect())
        })
    });
    let what = format!("Objects/AnimationCurve {id}");
    let (Some(times), Some(values)) = (times, values) else {
        return Err(field(what, "no KeyTime or KeyValueFloat array"));
    };
    let times: Vec<f32> = times
        .iter()
        .map(|&t| (t as f64 / TICKS_PER_SECOND) as f32)
        .collect();
    if times.is_empty() || times.len() != values.len() {
        return Err(field(
            what,
            format!("{} key times, {} values", times.len(), values.len()),
        ));
    }
    if values.iter().any(|v| !v.is_finite()) || times.windows(2).any(|w| w[1] < w[0]) {
        return Err(field(
            what,
            "key values not finite or key times not increasing",
        ));
    }
    Ok((times, values))
}

/// The connected scene: the objects and each model's parent.
struct Scene {
    objects: Objects,
    parent: HashMap<i64, i64>,
}

impl Scene {
    /// A model's parent where that is a limb node.
    fn limb_parent(&self, id: i64) -> Option<i64> {
        self.parent
            .get(&id)
            .copied()
            .filter(|p| self.objects.models.get(p).is_some_and(|m| m.is_limb))
    }

    /// The skeleton: the largest tree of limb nodes, depth first with children in file
    /// order (as BVH lists its joints); a warning when there are others.
    fn skeleton(&self, warnings: &mut Vec<String>) -> Result<Vec<i64>, FbxError> {
        let models = &self.objects.models;
        let ids: Vec<i64> = self
            .objects
            .model_order
            .iter()
            .copied()
            .filter(|id| models[id].is_limb)
            .collect();
        let roots: Vec<i64> = ids
            .iter()
            .copied()
            .filter(|&id| self.limb_parent(id).is_none())
            .collect();
        let tree_of = |root: i64| {
            let mut order = Vec::new();
            let mut stack = vec![root];
            while let Some(p) = stack.pop() {
                order.push(p);
                stack.extend(
                    ids.iter()
                        .rev()
                        .copied()
                        .filter(|&c| self.limb_parent(c) == Some(p)),
                );
            }
            order
        };
        let order = roots
            .iter()
            .map(|&r| tree_of(r))
            .max_by_key(Vec::len)
            .ok_or(FbxError::NoSkeleton)?;
        if roots.len() > 1 {
            warnings.push(format!(
                "{} skeletons of limb nodes; the largest (`{}`, {} joints) is read",
                roots.len(),
                models[&order[0]].name,
                order.len()
            ));
        }
        Ok(order)
    }

    /// A model's rest transform.
    fn model_local(&self, id: i64) -> Result<Local, FbxError> {
        let m = &self.objects.models[&id];
        m.local(m.translation, m.rotation_deg)
            .map_err(|e| field(format!("Objects/Model `{}`", m.name), e))
    }

    /// The joints of the skeleton `order`: the static nodes above its root and the file's
    /// up axis `up` go into the root's `above`.
    fn joints(&self, order: &[i64], up: Quat) -> Result<Vec<NodeJoint>, FbxError> {
        let models = &self.objects.models;
        let bind = &self.objects.bind;
        let mut above = Local::IDENTITY;
        let mut at = self.parent.get(&order[0]).copied();
        while let Some(id) = at.filter(|id| models.contains_key(id)) {
            above = self.model_local(id)?.then(above);
            at = self.parent.get(&id).copied();
        }
        let above_root = Local {
            translation: up * above.translation,
            rotation: up * above.rotation,
            scale: above.scale,
        };
        let index: HashMap<i64, usize> = order.iter().enumerate().map(|(i, &id)| (id, i)).collect();
        // Rest orientations from the bind pose when it holds every joint (the models' own
        // values are often the pose at the frame the file was saved on).
        // Exporters leave the leaf `..._end` bones out of it; their orientation is not used.
        let bound = order
            .iter()
            .filter(|id| !models[id].name.to_ascii_lowercase().ends_with("_end"))
            .all(|id| bind.contains_key(id));
        order
            .iter()
            .map(|&id| {
                let parent = self.limb_parent(id);
                let above = if parent.is_none() {
                    above_root
                } else {
                    Local::IDENTITY
                };
                let rest = self.model_local(id)?;
                let rest_orientation = match (bound, bind.get(&id), parent) {
                    (true, Some(&own), None) => up * own,
                    (true, Some(&own), Some(p)) => bind.get(&p).map_or(own, |b| b.inverse() * own),
                    _ => above.then(rest).rotation,
                };
                Ok(NodeJoint {
                    name: models[&id].name.clone(),
                    parent: parent.and_then(|p| index.get(&p).copied()),
                    above,
                    rest,
                    rest_orientation,
                })
            })
            .collect()
    }
}

/// Reads a binary FBX file as a clip, with notes of what was left out, and the axes line
/// of the import report.
pub fn read_fbx(bytes: &[u8]) -> Result<(Clip, Vec<String>, String), FbxError> {
    let parsed = fbxcel::tree::any::AnyTree::from_seekable_reader(std::io::Cursor::new(bytes))
        .map_err(|e| FbxError::Parse(e.to_string()))?;
    let fbxcel::tree::any::AnyTree::V7400(_, tree, _) = parsed else {
        return Err(FbxError::Parse(
            "an FBX version this reader does not know".into(),
        ));
    };
    let root = tree.root();
    let mut warnings = Vec::new();
    let objects = root
        .first_child_by_name("Objects")
        .ok_or_else(|| field("Objects", "missing"))?;
    let mut objects = Objects::read(objects, &mut warnings)?;
    let parent = objects.connect(root, &mut warnings);
    let scene = Scene { objects, parent };
    let order = scene.skeleton(&mut warnings)?;
    let (up, axes) = up_axis(root);
    let joints = scene.joints(&order, up)?;
    let models = &scene.objects.models;
    let times = order
        .iter()
        .flat_map(|id| models[id].curves.iter().flatten().flatten())
        .map(|(t, _)| t.as_slice());
    if times.clone().next().is_none() {
        return Err(FbxError::NoAnimation);
    }
    let (start, fps, frames) = key_rate(times).map_err(|m| field("Objects/AnimationCurve", m))?;
    let (clip, notes) = build_clip(&joints, start, fps, frames, |j, t| {
        let m = &models[&order[j]];
        (m.animated(0, t), m.animated(1, t).map(|r| m.rotation(r)))
    });
    warnings.extend(notes);
    Ok((clip, warnings, axes))
}
