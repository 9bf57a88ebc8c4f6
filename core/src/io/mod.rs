//! Files in and out: BVH (read and write), Xsens MVNX (read), glTF (read, and binary glTF
//! write), binary FBX (read), loading a capture and normalizing it (metres, Y up, 60 Hz), the take file kept
//! beside every capture, `.npy` matrices (whole or streamed), and atomic writes.

pub mod atomic;
pub mod bvh_read;
pub mod bvh_write;
pub mod capture;
pub mod error;
pub mod fbx_read;
pub mod gltf_read;
pub mod gltf_write;
pub mod json;
pub mod mvnx;
pub mod node_skeleton;
pub mod normalize;
pub mod npy;
pub mod regular_file;
pub mod take;
