//! Roles from the shape of the hierarchy, for rigs whose names say nothing (`joint1`,
//! `Bone.012`): the legs and the arms are the two pairs of identical limbs (same
//! sub-hierarchy, the longest such pairs), the legs the pair nearer the root (or the longer
//! one), the spine the path from the legs' joint to the arms', the head the chain left at
//! the arms' joint. Along each limb the upper and lower limb are the two consecutive bones
//! longest beside the joints that hang below them (lengths do not depend on the rest pose).
//! Left and right come from the motion: the character's left is `up x forward`, with
//! forward from heel to toe.

use std::collections::BTreeMap;

use glam::Vec3;

use super::clip::Clip;
use super::roles::{JointRole, RoleTable};
use super::skeleton::Joint;

/// The map name of a role table read from the hierarchy.
pub const TOPOLOGY_MAP: &str = "topology (the hierarchy's shape)";

/// A pair of identical limbs: the joint they hang from and their first joints.
#[derive(Clone, Copy, Debug)]
struct LimbPair {
    at: usize,
    limbs: [usize; 2],
    /// Length from `at` to the furthest leaf through one limb, file units.
    reach: f32,
}

/// The hierarchy as this reader sees it: each joint's children, the shape id of its
/// sub-hierarchy, the furthest reach below it along bone lengths (with and without End
/// Sites) and its number of joints.
struct Tree<'a> {
    joints: &'a [Joint],
    children: Vec<Vec<usize>>,
    shape: Vec<usize>,
    reach: Vec<f32>,
    /// The reach through joints only (no End Site at the tip).
    joint_reach: Vec<f32>,
    size: Vec<usize>,
}

impl<'a> Tree<'a> {
    fn of(joints: &'a [Joint]) -> Self {
        let n = joints.len();
        let mut children: Vec<Vec<usize>> = vec![Vec::new(); n];
        for (j, joint) in joints.iter().enumerate() {
            if let Some(p) = joint.parent {
                children[p].push(j);
            }
        }
        // Children before parents: joints are parents first.
        let mut shape = vec![0usize; n];
        let mut shapes: BTreeMap<Vec<usize>, usize> = BTreeMap::new();
        let mut reach = vec![0.0_f32; n];
        let mut joint_reach = vec![0.0_f32; n];
        let mut size = vec![1usize; n];
        for j in (0..n).rev() {
            let mut key: Vec<usize> = children[j].iter().map(|&c| shape[c]).collect();
            key.sort_unstable();
            let next = shapes.len();
            shape[j] = *shapes.entry(key).or_insert(next);
            let end = joints[j].end_site.map_or(0.0, Vec3::length);
            reach[j] = children[j]
                .iter()
                .map(|&c| joints[c].offset.length() + reach[c])
                .fold(end, f32::max);
            joint_reach[j] = children[j]
                .iter()
                .map(|&c| joints[c].offset.length() + joint_reach[c])
                .fold(0.0, f32::max);
            size[j] += children[j].iter().map(|&c| size[c]).sum::<usize>();
        }
        Self {
            joints,
            children,
            shape,
            reach,
            joint_reach,
            size,
        }
    }

    /// The pairs of limbs: exactly two children of one shape, of at least two joints each
    /// (five equal fingers are not limbs).
    fn pairs(&self) -> Vec<LimbPair> {
        let mut pairs: Vec<LimbPair> = Vec::new();
        for (j, kids) in self.children.iter().enumerate() {
            let mut by_shape: BTreeMap<usize, Vec<usize>> = BTreeMap::new();
            for &c in kids {
                by_shape.entry(self.shape[c]).or_default().push(c);
            }
            for group in by_shape.values() {
                if let [a, b] = group[..]
                    && self.size[a] >= 2
                {
                    pairs.push(LimbPair {
                        at: j,
                        limbs: [a, b],
                        reach: self.down_from(a),
                    });
                }
            }
        }
        pairs
    }

    /// The length from joint `c`'s parent to the furthest tip through `c`.
    fn down_from(&self, c: usize) -> f32 {
        self.joints[c].offset.length() + self.reach[c]
    }

    /// Whether joint `j` is `top` or below it.
    fn inside(&self, j: usize, top: usize) -> bool {
        let mut at = Some(j);
        while let Some(k) = at {
            if k == top {
                return true;
            }
            at = self.joints[k].parent;
        }
        false
    }

    /// A limb's main chain from `top`: the longest way down.
    fn chain(&self, top: usize) -> Vec<usize> {
        let mut chain = vec![top];
        let mut at = top;
        while let Some(&next) = self.children[at]
            .iter()
            .max_by(|&&a, &&b| self.down_from(a).total_cmp(&self.down_from(b)))
        {
            chain.push(next);
            at = next;
        }
        chain
    }

    /// The length of the bone below `chain[i]` (its End Site where it is the last).
    fn bone(&self, chain: &[usize], i: usize) -> f32 {
        chain.get(i + 1).map_or_else(
            || self.joints[chain[i]].end_site.map_or(0.0, Vec3::length),
            |&c| self.joints[c].offset.length(),
        )
    }

    /// Where along `chain` the upper and lower limb start: two consecutive bones, long,
    /// with few joints left below them (a hand or a foot): CMU's collarbone outgrows its
    /// forearm, but the forearm and the hand's joints are left below that pair.
    fn longest_two(&self, chain: &[usize]) -> usize {
        let score = |i: usize| {
            let below = chain.get(i + 2).map_or(0.0, |&j| self.joint_reach[j]);
            self.bone(chain, i) + self.bone(chain, i + 1) - below
        };
        (0..chain.len().saturating_sub(1))
            .max_by(|&a, &b| score(a).total_cmp(&score(b)))
            .unwrap_or(0)
    }
}

/// Roles read from the hierarchy and the motion, with notes on what decided the sides;
/// `None` when the hierarchy has not two pairs of identical limbs (or they are not arms
/// and legs in a shape this reads).
#[must_use]
pub fn roles_from_topology(clip: &Clip) -> Option<(RoleTable, Vec<String>)> {
    use JointRole as R;
    let joints = &clip.skeleton.joints;
    let tree = Tree::of(joints);
    // The two longest pairs of which neither lies inside the other's limbs.
    let mut pairs = tree.pairs();
    pairs.sort_by(|a, b| b.reach.total_cmp(&a.reach));
    let first = *pairs.first()?;
    let second = *pairs
        .iter()
        .skip(1)
        .find(|p| !first.limbs.iter().any(|&l| tree.inside(p.at, l)))?;
    // Legs: the pair whose joint the other's hangs below (the spine rises from the hips);
    // else the longer limbs.
    let (legs, arms) = if tree.inside(first.at, second.at) && first.at != second.at {
        (second, first)
    } else {
        (first, second)
    };
    if !tree.inside(arms.at, legs.at) && tree.inside(legs.at, arms.at) {
        return None;
    }
    // Hips: the legs' joint, or where the legs' and the arms' paths meet.
    let mut hips = legs.at;
    while !tree.inside(arms.at, hips) {
        hips = joints[hips].parent?;
    }
    let mut roles: BTreeMap<JointRole, usize> = BTreeMap::new();
    roles.insert(R::Hips, hips);
    let mut spine = Vec::new();
    let mut at = arms.at;
    while at != hips {
        spine.push(at);
        at = joints[at].parent?;
    }
    spine.reverse();
    for (&role, &j) in [R::Spine, R::Spine1, R::Spine2, R::Spine3]
        .iter()
        .zip(&spine)
    {
        roles.insert(role, j);
    }
    // Head: from the arms' joint, the longest other chain; the head is where it ends or
    // branches (a face), the neck its first joint when that is not the head.
    let neck = tree.children[arms.at]
        .iter()
        .copied()
        .filter(|c| !arms.limbs.contains(c) && !legs.limbs.contains(c))
        .max_by(|&a, &b| tree.down_from(a).total_cmp(&tree.down_from(b)))?;
    let mut head = neck;
    while let [only] = tree.children[head][..] {
        head = only;
    }
    roles.insert(R::Head, head);
    if head != neck {
        roles.insert(R::Neck, neck);
    }
    let (left_legs, left_arms, notes) =
        sides(clip, &legs, &arms, &|top| tree.chain(top), &|chain| {
            tree.longest_two(chain)
        });
    for (k, &limb) in legs.limbs.iter().enumerate() {
        let left = k == left_legs;
        let sided = |r: JointRole| if left { r } else { r.mirrored() };
        let c = tree.chain(limb);
        let i = tree.longest_two(&c);
        let leg = [R::LeftUpperLeg, R::LeftLowerLeg, R::LeftFoot, R::LeftToe];
        for (role, &j) in leg.iter().zip(&c[i..]) {
            roles.insert(sided(*role), j);
        }
    }
    for (k, &limb) in arms.limbs.iter().enumerate() {
        let left = k == left_arms;
        let sided = |r: JointRole| if left { r } else { r.mirrored() };
        let c = tree.chain(limb);
        let i = tree.longest_two(&c);
        if i > 0 {
            roles.insert(sided(R::LeftShoulder), c[i - 1]);
        }
        // A forearm that ends in an End Site gets its wrist later
        // (`roles::wrists_from_end_sites`).
        for (role, &j) in [R::LeftUpperArm, R::LeftForeArm, R::LeftHand]
            .iter()
            .zip(&c[i..])
        {
            roles.insert(sided(*role), j);
        }
    }
    Some((RoleTable::from_pairs(TOPOLOGY_MAP, roles), notes))
}

/// Which limb of each pair is the left one (index into `limbs`), from eight frames spread
/// through the clip: the character's left is `up x forward`, up from the legs' joint to
/// the arms', forward from heel to toe; without toes, the rest pose's BVH convention
/// (facing +Z, left at +X) decides.
fn sides(
    clip: &Clip,
    legs: &LimbPair,
    arms: &LimbPair,
    chain: &dyn Fn(usize) -> Vec<usize>,
    longest_two: &dyn Fn(&[usize]) -> usize,
) -> (usize, usize, Vec<String>) {
    let leg_chains = legs.limbs.map(chain);
    let ends = leg_chains.clone().map(|c| {
        let i = longest_two(&c);
        (c.get(i + 2).copied(), c.get(i + 3).copied())
    });
    let frames = clip.frame_count();
    let mut pose = crate::kinematics::fk::Pose::default();
    let mut votes = [0i32; 2];
    let mut notes = Vec::new();
    let toes = ends.iter().all(|(f, t)| f.is_some() && t.is_some());
    let samples: Vec<usize> = if toes && frames > 0 {
        (0..8).map(|k| k * frames / 8).collect()
    } else {
        Vec::new()
    };
    for &f in &samples {
        crate::kinematics::fk::pose_at(clip, f, &mut pose);
        let p = |j: usize| pose.world_positions[j];
        let feet = ends.map(|(foot, toe)| (foot.unwrap_or(0), toe.unwrap_or(0)));
        let forward = feet
            .iter()
            .map(|&(foot, toe)| p(toe) - p(foot))
            .sum::<Vec3>();
        let up = p(arms.at) - p(legs.at);
        let left = up.cross(forward);
        if left.length_squared() < 1e-12 {
            continue;
        }
        for (v, pair) in votes.iter_mut().zip([legs, arms]) {
            let across = p(pair.limbs[0]) - p(pair.limbs[1]);
            *v += if across.dot(left) >= 0.0 { 1 } else { -1 };
        }
    }
    let pick = |vote: i32, pair: &LimbPair| -> usize {
        if vote != 0 {
            usize::from(vote < 0)
        } else {
            // The rest pose, as BVH draws it: facing +Z, Y up, the left side at +X.
            let rest = crate::kinematics::fk::rest_pose(clip).world_positions;
            usize::from(rest[pair.limbs[0]].x < rest[pair.limbs[1]].x)
        }
    };
    if votes == [0, 0] {
        notes.push(
            "left and right from the rest pose's convention (facing +Z, left at +X): the legs have no toes to tell the facing from".to_owned(),
        );
    } else {
        notes.push(format!(
            "left and right from the motion: the character's left is up x forward (forward from heel to toe) in {} of {} frames looked at",
            votes[0].unsigned_abs().max(votes[1].unsigned_abs()),
            samples.len()
        ));
    }
    (pick(votes[0], legs), pick(votes[1], arms), notes)
}

/// The limb a role belongs to: "left arm", "right leg", ...; `None` for central roles.
fn limb_name(role: JointRole) -> Option<&'static str> {
    use super::side::Side;
    Side::BOTH.into_iter().find_map(|side| {
        let (arm, leg, collar) = match side {
            Side::Left => ("left arm", "left leg", JointRole::LeftShoulder),
            Side::Right => ("right arm", "right leg", JointRole::RightShoulder),
        };
        if side.arm().contains(&role) || role == collar {
            Some(arm)
        } else if side.leg().contains(&role) {
            Some(leg)
        } else {
            None
        }
    })
}

/// Warnings where names put a joint in another limb than the hierarchy's shape and the
/// motion do (`LeftHand` on a joint of the right arm, a "hand" in a leg): one per joint,
/// naming both. Empty when they agree or the hierarchy cannot be read.
#[must_use]
pub fn contradictions(clip: &Clip, names: &RoleTable) -> Vec<String> {
    let Some((shape, _)) = roles_from_topology(clip) else {
        return Vec::new();
    };
    let by_joint: BTreeMap<usize, JointRole> = shape.found().map(|(r, j)| (j, r)).collect();
    names
        .found()
        .filter_map(|(role, j)| {
            let named = limb_name(role)?;
            let seen = by_joint.get(&j).and_then(|&r| limb_name(r))?;
            (named != seen).then(|| {
                format!(
                    "joint `{}` is the {role} by its name ({}), but the hierarchy's shape and the motion put it in the {seen}",
                    clip.skeleton.joints[j].name, named
                )
            })
        })
        .collect()
}
