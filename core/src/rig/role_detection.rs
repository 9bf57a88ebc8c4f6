//! Which joint plays which role: the user's map when given, else the built-in table or the
//! reading of the joint names that finds the most roles.

use crate::rig::name_roles::roles_from_names;
use crate::rig::roles::{JointRole, RoleMap, RoleTable, builtin_maps};
use crate::rig::skeleton::Skeleton;

/// Picks the built-in (or user) map that gives a skeleton the most roles, preferring maps
/// that find every required role; names no table knows are read by
/// [`roles_from_names`]. Returns the table and the missing required roles.
#[must_use]
pub fn detect_roles(skeleton: &Skeleton, user_map: Option<&RoleMap>) -> RoleTable {
    if let Some(map) = user_map {
        return map.apply(skeleton);
    }
    let mut best: Option<(usize, usize, RoleTable)> = None;
    // The built-in tables first: on a tie they win, so captures they read keep their map.
    let maps = builtin_maps();
    let tables = maps
        .iter()
        .map(|map| map.apply(skeleton))
        .chain(std::iter::once(roles_from_names(skeleton)));
    for table in tables {
        let complete = JointRole::REQUIRED.len() - table.missing_required().len();
        let total = table.len();
        let better = match &best {
            None => true,
            Some((c, t, _)) => (complete, total) > (*c, *t),
        };
        if better {
            best = Some((complete, total, table));
        }
    }
    best.map(|(_, _, t)| t).unwrap_or_default()
}
