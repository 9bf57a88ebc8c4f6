//! The rig: skeletons (joints, offsets, channels), the roles joints play, body sides, and
//! clips (a skeleton with its motion). Roles come from the built-in name tables, else from
//! normalized names of any common convention ([`name_roles`]), else from the hierarchy's
//! shape and the motion ([`topology_roles`]).

pub mod clip;
pub mod name_roles;
pub mod role_detection;
pub mod roles;
pub mod side;
pub mod skeleton;
pub mod topology_roles;
