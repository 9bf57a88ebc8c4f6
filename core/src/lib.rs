//! Ringside core: the capture data model and every algorithm that needs no GUI or thread.
//!
//! Folders follow the data flow:
//!
//! ```text
//! rig ──> io ──> kinematics ──> cleanup ──> annotate ──> features
//! ```
//!
//! [`rig`] is the data model (skeleton, joint roles, sides, clips; roles from name tables,
//! normalized names or the hierarchy's shape). [`io`] reads BVH, MVNX, glTF or FBX
//! into a clip in file units, finds roles and normalizes it ([`io::capture::load_capture`]:
//! metres, Y up, 60 Hz) into a [`Capture`], keeps everything done to a capture in the take
//! file beside it, and writes atomically. [`kinematics`] turns local rotations into world
//! positions (FK), solves two-bone IK and gives the character-local frame features live in.
//! [`cleanup`] finds planted feet (contacts), pins them and fixes root drift, and measures
//! foot skating. [`annotate`] labels punches and steps (auto and manual, undoable) and
//! holds the punch target volume the synthesizer aims over and the evaluation punches at.
//! [`features`] builds the thesis' X/G/Y rows (one builder for training and the live
//! controller) and [`features::dataset`] cuts, splits, normalizes and stores them as `.npy`,
//! streaming one take at a time to the files.
//! Beside the flow: [`synth`] makes procedural sparring takes with ground truth (the shipped
//! sample data), [`rng`] is the deterministic random source it and the trainer share, and
//! [`param_check`] is the one error every settings check returns.

pub mod annotate;
pub mod cleanup;
pub mod features;
pub mod io;
pub mod kinematics;
pub mod param_check;
pub mod rig;
pub mod rng;
pub mod synth;

pub use io::capture::{Capture, CaptureFormat, ImportReport, LoadOptions, load_capture};
pub use io::error::{BvhError, LoadError, MvnxError};
pub use param_check::ParamError;
pub use rig::clip::Clip;
pub use rig::roles::{JointRole, RoleMap, RoleTable};
pub use rig::skeleton::{Channel, Joint, Skeleton};
