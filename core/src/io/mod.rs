//! File formats: BVH (read and write) and Xsens MVNX (read).

pub mod bvh_read;
pub mod bvh_write;
pub mod mvnx;
