//! Roles from joint names of any common convention, for rigs no built-in map names: names
//! are normalized (namespaces such as `mixamorig:` or `Armature|`, prefixes such as `Bip01`
//! or `DEF-`, case, separators and camel case), the side is read from a token anywhere
//! (`Left`, `L`, `l_`, `_L`, `.L`, `Lf`), the body part from its synonyms, and each limb
//! is then assigned along its chain (hand or foot at the end, the two joints above it), so
//! `Shoulder` can be a collarbone in one rig and an upper arm in another.

use std::collections::BTreeMap;

use super::roles::{JointRole, RoleTable};
use super::skeleton::Skeleton;

/// Prefixes of a name (after its namespace) that say nothing about the body part.
const PREFIXES: [&str; 7] = [
    "mixamorig",
    "bip001",
    "bip01",
    "character",
    "def",
    "armature",
    "b",
];

/// The map name of a role table read from normalized joint names.
pub const NAMES_MAP: &str = "names (normalized)";

/// What a normalized name says: its side (`Some(true)` left) and its body part.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct NameParts {
    /// `Some(true)` left, `Some(false)` right, `None` central or unknown.
    pub left: Option<bool>,
    /// The remaining tokens joined, lower case (`upperarm`, `forearm`, `spine001`).
    pub part: String,
}

/// Splits a joint name into side and body part.
#[must_use]
pub fn name_parts(name: &str) -> NameParts {
    let base = name.rsplit([':', '|']).next().unwrap_or(name);
    // Tokens at separators and at camel-case boundaries (`LeftUpperArm`, `LHand`).
    let mut tokens: Vec<String> = Vec::new();
    for piece in base.split(['_', '.', '-', ' ']) {
        let chars: Vec<char> = piece.chars().collect();
        let mut current = String::new();
        for (i, &c) in chars.iter().enumerate() {
            let boundary = i > 0
                && c.is_uppercase()
                && (chars[i - 1].is_lowercase()
                    || chars.get(i + 1).is_some_and(|n| n.is_lowercase()));
            if boundary && !current.is_empty() {
                tokens.push(std::mem::take(&mut current));
            }
            current.push(c);
        }
        if !current.is_empty() {
            tokens.push(current);
        }
    }
    let mut tokens: Vec<String> = tokens.into_iter().map(|t| t.to_lowercase()).collect();
    // Leading prefixes (`Bip01`, `Character1`, `DEF`), digits after them included.
    while tokens.len() > 1 {
        let raw = tokens[0].as_str();
        let t = raw.trim_end_matches(|c: char| c.is_ascii_digit());
        if PREFIXES.contains(&raw) || PREFIXES.contains(&t) {
            tokens.remove(0);
        } else {
            break;
        }
    }
    let mut left = None;
    tokens.retain(|t| {
        let side = match t.as_str() {
            "left" | "l" | "lf" | "lft" => Some(true),
            "right" | "r" | "rt" | "rgt" => Some(false),
            _ => None,
        };
        if side.is_some() && left.is_none() {
            left = side;
            false
        } else {
            true
        }
    });
    NameParts {
        left,
        part: tokens.concat(),
    }
}

/// Mirror partner of every name: the name with the other side token and the same body part
/// (`LeftArm` and `RightArm`, `upper_arm.L` and `upper_arm.R`, `Hand_L` and `Hand_R`);
/// a name without a side, or whose partner is missing, is its own.
#[must_use]
pub fn mirror_partners<S: AsRef<str>>(names: &[S]) -> Vec<usize> {
    let parts: Vec<NameParts> = names.iter().map(|n| name_parts(n.as_ref())).collect();
    parts
        .iter()
        .enumerate()
        .map(|(j, p)| {
            p.left
                .and_then(|left| {
                    parts
                        .iter()
                        .position(|q| q.left == Some(!left) && q.part == p.part)
                })
                .unwrap_or(j)
        })
        .collect()
}

/// The limb part a name stands for, before the chain settles ambiguous ones.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Limb {
    /// Collarbone, or upper arm in rigs whose `Shoulder` is the upper arm.
    Shoulder,
    UpperArm,
    ForeArm,
    Hand,
    UpperLeg,
    LowerLeg,
    Foot,
    Toe,
}

fn limb_of(part: &str) -> Option<Limb> {
    Some(match part {
        "shoulder" | "collar" | "clavicle" | "collarbone" => Limb::Shoulder,
        "arm" | "upperarm" | "uparm" | "humerus" => Limb::UpperArm,
        "forearm" | "lowerarm" | "elbow" | "loarm" => Limb::ForeArm,
        "hand" | "wrist" => Limb::Hand,
        "upleg" | "upperleg" | "thigh" | "hip" | "femur" => Limb::UpperLeg,
        "leg" | "lowerleg" | "shin" | "knee" | "calf" | "loleg" => Limb::LowerLeg,
        "foot" | "ankle" => Limb::Foot,
        "toe" | "toes" | "toebase" | "ball" | "toe0" => Limb::Toe,
        _ => return None,
    })
}

/// Roles from names alone (see the module). Joints are taken in skeleton order, parents
/// first, and the first joint fitting a role keeps it.
#[must_use]
pub fn roles_from_names(skeleton: &Skeleton) -> RoleTable {
    use JointRole as R;
    let parts: Vec<NameParts> = skeleton
        .joints
        .iter()
        .map(|j| name_parts(&j.name))
        .collect();
    let parent = |j: usize| skeleton.joints[j].parent;
    let mut roles: BTreeMap<JointRole, usize> = BTreeMap::new();
    let give = |role: JointRole, j: usize, roles: &mut BTreeMap<JointRole, usize>| {
        if !roles.values().any(|&v| v == j) {
            roles.entry(role).or_insert(j);
        }
    };
    // Centre: hips, spine chain, neck, head.
    for (j, p) in parts.iter().enumerate() {
        if p.left.is_some() {
            continue;
        }
        let word = p.part.trim_end_matches(|c: char| c.is_ascii_digit());
        match word {
            "hips" | "pelvis" | "hip" => give(R::Hips, j, &mut roles),
            "neck" => give(R::Neck, j, &mut roles),
            "head" => give(R::Head, j, &mut roles),
            _ => {}
        }
    }
    if !roles.contains_key(&R::Head)
        && let Some(j) = parts.iter().position(|p| {
            p.left.is_none() && p.part.trim_end_matches(|c: char| c.is_ascii_digit()) == "face"
        })
    {
        give(R::Head, j, &mut roles);
    }
    if let Some(&hips) = roles.get(&R::Hips) {
        let spine_roles = [R::Spine, R::Spine1, R::Spine2, R::Spine3];
        let mut next = 0;
        for (j, p) in parts.iter().enumerate() {
            let word = p.part.trim_end_matches(|c: char| c.is_ascii_digit());
            let is_spine = p.left.is_none()
                && matches!(
                    word,
                    "spine"
                        | "chest"
                        | "abdomen"
                        | "torso"
                        | "back"
                        | "lowerback"
                        | "upperchest"
                        | "ab"
                );
            if is_spine && next < spine_roles.len() && descends(skeleton, j, hips) {
                give(spine_roles[next], j, &mut roles);
                next += 1;
            }
        }
    }
    // Limbs, side by side: find the hand (foot), then walk up its chain.
    for left in [true, false] {
        let sided = |r: JointRole| if left { r } else { r.mirrored() };
        let of = |limb: Limb| {
            parts
                .iter()
                .enumerate()
                .find(|(_, p)| p.left == Some(left) && limb_of(&p.part) == Some(limb))
                .map(|(j, _)| j)
        };
        let limb_at = |j: usize| {
            (parts[j].left == Some(left))
                .then(|| limb_of(&parts[j].part))
                .flatten()
        };
        // Gives `chain[0]` to `end` and each next role to the joint above it while that is a
        // limb joint of this side; returns the joint the last role of the chain went to.
        let walk_up = |end: usize, chain: &[JointRole], roles: &mut BTreeMap<JointRole, usize>| {
            let mut at = Some(end);
            for (k, &role) in chain.iter().enumerate() {
                let j = at.filter(|&j| k == 0 || limb_at(j).is_some())?;
                give(sided(role), j, roles);
                if k == chain.len() - 1 {
                    return Some(j);
                }
                at = parent(j);
            }
            None
        };
        // A rig without hand joints stops at the forearm (its End Site becomes the wrist:
        // `roles::wrists_from_end_sites`).
        let upper = match of(Limb::Hand) {
            Some(hand) => walk_up(
                hand,
                &[R::LeftHand, R::LeftForeArm, R::LeftUpperArm],
                &mut roles,
            ),
            None => of(Limb::ForeArm)
                .and_then(|f| walk_up(f, &[R::LeftForeArm, R::LeftUpperArm], &mut roles)),
        };
        if let Some(upper) = upper
            && let Some(s) = parent(upper).filter(|&p| limb_at(p) == Some(Limb::Shoulder))
        {
            give(sided(R::LeftShoulder), s, &mut roles);
        }
        if let Some(foot) = of(Limb::Foot) {
            walk_up(
                foot,
                &[R::LeftFoot, R::LeftLowerLeg, R::LeftUpperLeg],
                &mut roles,
            );
            if let Some(toe) =
                (0..parts.len()).find(|&j| parent(j) == Some(foot) && limb_at(j) == Some(Limb::Toe))
            {
                give(sided(R::LeftToe), toe, &mut roles);
            }
        }
    }
    RoleTable::from_pairs(NAMES_MAP, roles)
}

/// Whether `j` lies below `ancestor`.
fn descends(skeleton: &Skeleton, j: usize, ancestor: usize) -> bool {
    let mut at = skeleton.joints[j].parent;
    while let Some(p) = at {
        if p == ancestor {
            return true;
        }
        at = skeleton.joints[p].parent;
    }
    false
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mirror_partners_pair_sides_in_every_style() {
        let names = [
            "Hips",
            "LeftUpLeg",
            "RightUpLeg",
            "upper_arm.L",
            "upper_arm.R",
            "Hand_L",
            "Hand_R",
            "mixamorig:LeftToeBase",
            "mixamorig:RightToeBase",
            "l_wrist",
            "LeftEye",
        ];
        // LeftEye has no partner and stays its own, like the central Hips.
        assert_eq!(
            mirror_partners(&names),
            vec![0, 2, 1, 4, 3, 6, 5, 8, 7, 9, 10]
        );
    }

    #[test]
    fn names_split_into_side_and_part_in_every_style() {
        let cases = [
            ("LeftUpperArm", Some(true), "upperarm"),
            ("UpperArm_L", Some(true), "upperarm"),
            ("upper_arm.L", Some(true), "upperarm"),
            ("l_hand", Some(true), "hand"),
            ("mixamorig:RightForeArm", Some(false), "forearm"),
            ("Bip01 R Thigh", Some(false), "thigh"),
            ("DEF-shin.R", Some(false), "shin"),
            ("Armature|LHand", Some(true), "hand"),
            ("Character1_LeftFoot", Some(true), "foot"),
            ("RtAnkle", Some(false), "ankle"),
            ("spine.001", None, "spine001"),
            ("Hips", None, "hips"),
        ];
        for (name, left, part) in cases {
            let p = name_parts(name);
            assert_eq!((p.left, p.part.as_str()), (left, part), "{name}");
        }
    }
}
