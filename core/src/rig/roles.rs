//! Joint roles: algorithms ask for "the left hand", never for a file's joint names.
//!
//! Built-in name maps cover Xsens BVH, Xsens MVNX, CMU (both the original and the 3ds-Max
//! friendly naming), the Motion Builder style used by many BVH exporters, and Mixamo
//! (`mixamorig:` prefix). A user can load any other map from JSON (`{"JointName": "LeftHand"}`).

use std::collections::BTreeMap;
use std::fmt;

use serde::{Deserialize, Serialize};

use crate::rig::skeleton::Skeleton;

/// What a joint is for, independent of how a file names it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum JointRole {
    /// The pelvis; root of the hierarchy.
    Hips,
    /// Lowest spine joint.
    Spine,
    /// Second spine joint.
    Spine1,
    /// Third spine joint.
    Spine2,
    /// Fourth spine joint (upper chest).
    Spine3,
    /// Base of the neck.
    Neck,
    /// Head joint.
    Head,
    /// Left clavicle / collar.
    LeftShoulder,
    /// Left shoulder joint (drives the upper arm).
    LeftUpperArm,
    /// Left elbow (drives the forearm).
    LeftForeArm,
    /// Left wrist (drives the hand).
    LeftHand,
    /// Right clavicle / collar.
    RightShoulder,
    /// Right shoulder joint.
    RightUpperArm,
    /// Right elbow.
    RightForeArm,
    /// Right wrist.
    RightHand,
    /// Left hip joint (drives the thigh).
    LeftUpperLeg,
    /// Left knee.
    LeftLowerLeg,
    /// Left ankle.
    LeftFoot,
    /// Left ball of the foot / toe.
    LeftToe,
    /// Right hip joint.
    RightUpperLeg,
    /// Right knee.
    RightLowerLeg,
    /// Right ankle.
    RightFoot,
    /// Right ball of the foot / toe.
    RightToe,
}

impl JointRole {
    /// Every role, in declaration order.
    pub const ALL: [JointRole; 23] = [
        JointRole::Hips,
        JointRole::Spine,
        JointRole::Spine1,
        JointRole::Spine2,
        JointRole::Spine3,
        JointRole::Neck,
        JointRole::Head,
        JointRole::LeftShoulder,
        JointRole::LeftUpperArm,
        JointRole::LeftForeArm,
        JointRole::LeftHand,
        JointRole::RightShoulder,
        JointRole::RightUpperArm,
        JointRole::RightForeArm,
        JointRole::RightHand,
        JointRole::LeftUpperLeg,
        JointRole::LeftLowerLeg,
        JointRole::LeftFoot,
        JointRole::LeftToe,
        JointRole::RightUpperLeg,
        JointRole::RightLowerLeg,
        JointRole::RightFoot,
        JointRole::RightToe,
    ];

    /// Roles every loaded skeleton must have (spine joints, neck, collars and toes are
    /// optional: some captures have none).
    pub const REQUIRED: [JointRole; 14] = [
        JointRole::Hips,
        JointRole::Head,
        JointRole::LeftUpperArm,
        JointRole::LeftForeArm,
        JointRole::LeftHand,
        JointRole::RightUpperArm,
        JointRole::RightForeArm,
        JointRole::RightHand,
        JointRole::LeftUpperLeg,
        JointRole::LeftLowerLeg,
        JointRole::LeftFoot,
        JointRole::RightUpperLeg,
        JointRole::RightLowerLeg,
        JointRole::RightFoot,
    ];

    /// The same role on the other side of the body (itself for central joints).
    #[must_use]
    pub fn mirrored(self) -> Self {
        use JointRole::{
            LeftFoot, LeftForeArm, LeftHand, LeftLowerLeg, LeftShoulder, LeftToe, LeftUpperArm,
            LeftUpperLeg, RightFoot, RightForeArm, RightHand, RightLowerLeg, RightShoulder,
            RightToe, RightUpperArm, RightUpperLeg,
        };
        match self {
            LeftShoulder => RightShoulder,
            LeftUpperArm => RightUpperArm,
            LeftForeArm => RightForeArm,
            LeftHand => RightHand,
            RightShoulder => LeftShoulder,
            RightUpperArm => LeftUpperArm,
            RightForeArm => LeftForeArm,
            RightHand => LeftHand,
            LeftUpperLeg => RightUpperLeg,
            LeftLowerLeg => RightLowerLeg,
            LeftFoot => RightFoot,
            LeftToe => RightToe,
            RightUpperLeg => LeftUpperLeg,
            RightLowerLeg => LeftLowerLeg,
            RightFoot => LeftFoot,
            RightToe => LeftToe,
            other => other,
        }
    }

    /// Parses a role name as printed by `Debug` (`"LeftHand"`), case-insensitive.
    #[must_use]
    pub fn parse(name: &str) -> Option<Self> {
        Self::ALL
            .iter()
            .copied()
            .find(|r| format!("{r:?}").eq_ignore_ascii_case(name))
    }
}

impl fmt::Display for JointRole {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Debug::fmt(self, f)
    }
}

/// A named map from joint names to roles.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RoleMap {
    /// Name shown in reports (`"Xsens BVH"`).
    pub name: String,
    /// Joint name (compared case-insensitively, after the prefix is stripped) to role.
    pub joints: BTreeMap<String, JointRole>,
    /// A namespace prefix stripped from joint names before lookup (`"mixamorig:"`).
    #[serde(default)]
    pub strip_prefix: Option<String>,
}

/// The joint index of each role found in a skeleton.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RoleTable {
    /// Which map produced this table.
    pub map_name: String,
    indices: BTreeMap<JointRole, usize>,
}

impl RoleTable {
    /// Joint index playing `role`, if any.
    #[must_use]
    pub fn get(&self, role: JointRole) -> Option<usize> {
        self.indices.get(&role).copied()
    }

    /// Joint index of a role that [`JointRole::REQUIRED`] guarantees (falls back to the
    /// root for optional roles that are absent).
    #[must_use]
    pub fn joint(&self, role: JointRole) -> usize {
        self.get(role).unwrap_or(0)
    }

    /// Roles found, in role order.
    pub fn found(&self) -> impl Iterator<Item = (JointRole, usize)> + '_ {
        self.indices.iter().map(|(r, i)| (*r, *i))
    }

    /// How many roles were found.
    #[must_use]
    pub fn len(&self) -> usize {
        self.indices.len()
    }

    /// True when no role was found.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.indices.is_empty()
    }

    /// Which side each joint's limb is on: 0 the trunk and head, 1 left, 2 right (a joint
    /// under a left shoulder, upper arm or upper leg is left); `parents` as the skeleton's.
    #[must_use]
    pub fn limb_sides(&self, parents: &[Option<usize>]) -> Vec<u8> {
        use JointRole as R;
        let mut side = vec![0_u8; parents.len()];
        for (roots, s) in [
            ([R::LeftShoulder, R::LeftUpperArm, R::LeftUpperLeg], 1),
            ([R::RightShoulder, R::RightUpperArm, R::RightUpperLeg], 2),
        ] {
            for role in roots {
                if let Some(j) = self.get(role).filter(|&j| j < side.len()) {
                    side[j] = s;
                }
            }
        }
        // Parents come before children in a skeleton: one pass carries the side down.
        for j in 0..parents.len() {
            if side[j] == 0
                && let Some(p) = parents[j].filter(|&p| p < j)
            {
                side[j] = side[p];
            }
        }
        side
    }

    /// Gives `role` to joint `joint` (for a joint added after detection).
    pub fn set(&mut self, role: JointRole, joint: usize) {
        self.indices.insert(role, joint);
    }

    /// Required roles that are missing.
    #[must_use]
    pub fn missing_required(&self) -> Vec<JointRole> {
        JointRole::REQUIRED
            .iter()
            .copied()
            .filter(|r| !self.indices.contains_key(r))
            .collect()
    }

    /// Builds a table directly from (role, joint) pairs.
    #[must_use]
    pub fn from_pairs(map_name: &str, pairs: impl IntoIterator<Item = (JointRole, usize)>) -> Self {
        Self {
            map_name: map_name.to_owned(),
            indices: pairs.into_iter().collect(),
        }
    }
}

/// Why a role map file could not be read.
#[derive(Debug, thiserror::Error)]
pub enum RoleMapError {
    /// Not JSON of either accepted shape (with the line and column).
    #[error("role map JSON: {0}")]
    Json(#[source] serde_json::Error),
    /// A role name that is not one of [`JointRole::ALL`].
    #[error("role map JSON: joint `{joint}` has unknown role `{role}` (known: {known})", known = JointRole::ALL.map(|r| r.to_string()).join(", "))]
    UnknownRole {
        /// The joint name in the file.
        joint: String,
        /// The role name given.
        role: String,
    },
}

impl RoleMap {
    /// Builds a map from `(name, role)` pairs.
    #[must_use]
    pub fn new(name: &str, pairs: &[(&str, JointRole)], strip_prefix: Option<&str>) -> Self {
        Self {
            name: name.to_owned(),
            joints: pairs
                .iter()
                .map(|(n, r)| (n.to_ascii_lowercase(), *r))
                .collect(),
            strip_prefix: strip_prefix.map(str::to_owned),
        }
    }

    /// Reads a user map from JSON: either `{"name": .., "joints": {..}}` or a bare
    /// `{"JointName": "RoleName", ...}` object.
    pub fn from_json(text: &str) -> Result<Self, RoleMapError> {
        if let Ok(mut map) = serde_json::from_str::<RoleMap>(text) {
            map.joints = map
                .joints
                .into_iter()
                .map(|(k, v)| (k.to_ascii_lowercase(), v))
                .collect();
            return Ok(map);
        }
        let raw: BTreeMap<String, String> =
            serde_json::from_str(text).map_err(RoleMapError::Json)?;
        let mut joints = BTreeMap::new();
        for (name, role) in raw {
            let parsed = JointRole::parse(&role).ok_or_else(|| RoleMapError::UnknownRole {
                joint: name.clone(),
                role: role.clone(),
            })?;
            joints.insert(name.to_ascii_lowercase(), parsed);
        }
        Ok(Self {
            name: "user map".to_owned(),
            joints,
            strip_prefix: None,
        })
    }

    /// Applies the map to a skeleton. The first joint with a role wins (parent-before-child
    /// order), so a role is never given twice.
    #[must_use]
    pub fn apply(&self, skeleton: &Skeleton) -> RoleTable {
        let mut indices = BTreeMap::new();
        for (i, joint) in skeleton.joints.iter().enumerate() {
            let mut name = joint.name.as_str();
            if let Some(prefix) = &self.strip_prefix
                && let Some(pos) = name.find(prefix.as_str())
            {
                name = &name[pos + prefix.len()..];
                // `mixamorig1:` and similar numbered namespaces.
                if let Some(colon) = name.find(':')
                    && name[..colon].chars().all(|c| c.is_ascii_digit())
                {
                    name = &name[colon + 1..];
                }
            }
            let key = name.to_ascii_lowercase();
            if let Some(role) = self.joints.get(&key) {
                indices.entry(*role).or_insert(i);
            }
        }
        RoleTable {
            map_name: self.name.clone(),
            indices,
        }
    }
}

/// The built-in maps, in the order they are tried.
#[must_use]
pub fn builtin_maps() -> Vec<RoleMap> {
    use JointRole as R;
    let sides = |left: bool, names: [&'static str; 8]| -> Vec<(String, JointRole)> {
        let roles_left = [
            R::LeftShoulder,
            R::LeftUpperArm,
            R::LeftForeArm,
            R::LeftHand,
            R::LeftUpperLeg,
            R::LeftLowerLeg,
            R::LeftFoot,
            R::LeftToe,
        ];
        let side = if left { "Left" } else { "Right" };
        names
            .iter()
            .zip(roles_left)
            .map(|(n, r)| (format!("{side}{n}"), if left { r } else { r.mirrored() }))
            .collect()
    };
    let build = |name: &str,
                 center: &[(&str, JointRole)],
                 limbs: [&'static str; 8],
                 extra: &[(&str, JointRole)],
                 prefix: Option<&str>| {
        let mut pairs: Vec<(String, JointRole)> =
            center.iter().map(|(n, r)| ((*n).to_owned(), *r)).collect();
        pairs.extend(sides(true, limbs));
        pairs.extend(sides(false, limbs));
        pairs.extend(extra.iter().map(|(n, r)| ((*n).to_owned(), *r)));
        let refs: Vec<(&str, JointRole)> = pairs.iter().map(|(n, r)| (n.as_str(), *r)).collect();
        RoleMap::new(name, &refs, prefix)
    };
    let xsens_limbs = [
        "Collar", "Shoulder", "Elbow", "Wrist", "Hip", "Knee", "Ankle", "Toe",
    ];
    let cmu_limbs = [
        "Shoulder", "Arm", "ForeArm", "Hand", "UpLeg", "Leg", "Foot", "ToeBase",
    ];
    vec![
        build(
            "Xsens BVH",
            &[
                ("Hips", R::Hips),
                ("Chest", R::Spine),
                ("Chest2", R::Spine1),
                ("Chest3", R::Spine2),
                ("Chest4", R::Spine3),
                ("Neck", R::Neck),
                ("Head", R::Head),
            ],
            xsens_limbs,
            &[],
            None,
        ),
        build(
            "Xsens MVNX",
            &[
                ("Pelvis", R::Hips),
                ("L5", R::Spine),
                ("L3", R::Spine1),
                ("T12", R::Spine2),
                ("T8", R::Spine3),
                ("Neck", R::Neck),
                ("Head", R::Head),
            ],
            [
                "Shoulder", "UpperArm", "ForeArm", "Hand", "UpperLeg", "LowerLeg", "Foot", "Toe",
            ],
            &[],
            None,
        ),
        build(
            "CMU (3ds Max)",
            &[
                ("Hips", R::Hips),
                ("lowerback", R::Spine),
                ("Chest", R::Spine1),
                ("Chest2", R::Spine2),
                ("lowerneck", R::Neck),
                ("Head", R::Head),
            ],
            xsens_limbs,
            &[],
            None,
        ),
        build(
            "Motion Builder BVH",
            &[
                ("Hips", R::Hips),
                ("Ab", R::Spine),
                ("Chest", R::Spine1),
                ("Chest2", R::Spine2),
                ("Neck", R::Neck),
                ("Head", R::Head),
            ],
            xsens_limbs,
            &[("LeftToes", R::LeftToe), ("RightToes", R::RightToe)],
            None,
        ),
        build(
            "CMU",
            &[
                ("Hips", R::Hips),
                ("LowerBack", R::Spine),
                ("Spine", R::Spine1),
                ("Spine1", R::Spine2),
                ("Neck", R::Neck),
                ("Head", R::Head),
            ],
            cmu_limbs,
            &[],
            None,
        ),
        build(
            "Mixamo",
            &[
                ("Hips", R::Hips),
                ("Spine", R::Spine),
                ("Spine1", R::Spine1),
                ("Spine2", R::Spine2),
                ("Neck", R::Neck),
                ("Head", R::Head),
            ],
            cmu_limbs,
            &[],
            Some("mixamorig"),
        ),
    ]
}

/// Where a side has a forearm but no hand joint and the forearm ends in an End Site (rigs
/// that stop at the wrist, as some Blender exports do), a wrist joint is added at that End
/// Site (a child of the forearm without channels, so it turns with it) and takes the hand's
/// role. Returns one note per joint added.
pub fn wrists_from_end_sites(clip: &mut crate::Clip, roles: &mut RoleTable) -> Vec<String> {
    let mut notes = Vec::new();
    for (forearm_role, hand_role, side) in [
        (JointRole::LeftForeArm, JointRole::LeftHand, "left"),
        (JointRole::RightForeArm, JointRole::RightHand, "right"),
    ] {
        let Some(forearm) = roles.get(forearm_role) else {
            continue;
        };
        let joints = &clip.skeleton.joints;
        let leaf = !joints.iter().any(|j| j.parent == Some(forearm));
        let (None, true, Some(end)) = (roles.get(hand_role), leaf, joints[forearm].end_site) else {
            continue;
        };
        let n = joints.len();
        let name = format!("{}_wrist", joints[forearm].name);
        clip.skeleton.joints[forearm].end_site = None;
        clip.skeleton.joints.push(crate::Joint {
            name: name.clone(),
            parent: Some(forearm),
            offset: end,
            channels: Vec::new(),
            end_site: None,
        });
        let frames = clip.frame_count();
        let mut rotations = Vec::with_capacity(frames * (n + 1));
        for frame in clip.rotations.chunks_exact(n) {
            rotations.extend_from_slice(frame);
            rotations.push(glam::Quat::IDENTITY);
        }
        clip.rotations = rotations;
        roles.set(hand_role, n);
        notes.push(format!(
            "the {side} forearm `{}` has no hand joint; its End Site is taken as the wrist (joint `{name}` added)",
            clip.skeleton.joints[forearm].name
        ));
    }
    notes
}

/// A warning when the joints named left stand on the character's right (the names or the
/// map may have the sides swapped): over eight frames spread through the clip (Y up), the
/// facing from the feet (ankle to toe, both feet) and the left hip against the right along
/// the character's left. `None` when the sides agree, or the rig lacks toes to tell.
#[must_use]
pub fn sides_contradicted(clip: &crate::Clip, roles: &RoleTable) -> Option<String> {
    use JointRole as R;
    let joints = [
        R::LeftUpperLeg,
        R::RightUpperLeg,
        R::LeftFoot,
        R::RightFoot,
        R::LeftToe,
        R::RightToe,
    ]
    .map(|r| roles.get(r));
    let [Some(lh), Some(rh), Some(lf), Some(rf), Some(lt), Some(rt)] = joints else {
        return None;
    };
    let frames = clip.frame_count();
    if frames == 0 {
        return None;
    }
    // FK of the eight frames looked at only (a 10-minute take has 36,000).
    let mut pose = crate::kinematics::fk::Pose::default();
    let (mut agree, mut disagree) = (0, 0);
    for k in 0..8 {
        crate::kinematics::fk::pose_at(clip, k * frames / 8, &mut pose);
        let p = |j: usize| pose.world_positions[j];
        let forward = (p(lt) - p(lf)) + (p(rt) - p(rf));
        let left = glam::Vec3::new(forward.z, 0.0, -forward.x);
        let across = p(lh) - p(rh);
        if left.length() < 1e-6 || across.length() < 1e-6 {
            continue;
        }
        if across.dot(left) >= 0.0 {
            agree += 1;
        } else {
            disagree += 1;
        }
    }
    (disagree > agree + 2).then(|| {
        format!(
            "the joints named left stand on the character's right in {disagree} of {} frames looked at (facing from the feet): the names or the role map may have the sides swapped",
            agree + disagree
        )
    })
}
