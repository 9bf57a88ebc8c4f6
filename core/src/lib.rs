//! Ringside core: the capture data model and every algorithm that needs no GUI or thread.
//!
//! Data flow: a file is read by [`io`] (BVH or MVNX) into a [`Clip`] in file units, joint
//! roles are found by [`roles`], and [`capture::load_capture`] normalizes it
//! ([`normalize`]: metres, Y up, 60 Hz) into a [`Capture`]. [`fk`] turns local rotations into
//! world positions for every later step; [`local_frame`] gives the character-local frame all
//! features live in, and [`ik`] the two-bone solver. [`synth`] makes procedural sparring takes
//! with ground truth (the shipped sample data), written atomically ([`atomic`]).
//! [`contacts`] finds planted feet, [`cleanup`] pins them (IK) and fixes root drift, and
//! [`metrics`] measures foot skating before and after. [`annotate`] labels punches and steps
//! (auto and manual, undoable), and [`take`] keeps everything done to a capture beside it.
//! [`features`] builds the thesis' X/G/Y rows (one builder for training and the live
//! controller) and [`dataset`] cuts, splits, normalizes and stores them as `.npy`.

pub mod annotate;
pub mod atomic;
pub mod capture;
pub mod cleanup;
pub mod clip;
pub mod contacts;
pub mod dataset;
pub mod error;
pub mod features;
pub mod fk;
pub mod ik;
pub mod io;
pub mod local_frame;
pub mod metrics;
pub mod normalize;
pub mod roles;
pub mod side;
pub mod skeleton;
pub mod synth;
pub mod take;

pub use capture::{Capture, CaptureFormat, ImportReport, LoadOptions, load_capture};
pub use clip::Clip;
pub use error::{BvhError, LoadError, MvnxError};
pub use roles::{JointRole, RoleMap, RoleTable};
pub use skeleton::{Channel, Joint, Skeleton};
