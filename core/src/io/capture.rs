//! Loading a capture file: read (BVH, MVNX, glTF or FBX), find joint roles, normalize to the canonical
//! clip, and report every decision taken on the way.

use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::io::bvh_read::parse_bvh;
use crate::io::error::LoadError;
use crate::io::fbx_read::read_fbx;
use crate::io::gltf_read::read_gltf;
use crate::io::mvnx::{XsensContacts, read_mvnx};
use crate::io::normalize::{
    LengthUnit, NormalizeOptions, UnitDecision, bone_height, decide_unit_checked, detect_up_axis,
    nearest_source_frame, resample, rest_height, rotate_clip, scale_clip,
};
use crate::io::regular_file::regular_file;
use crate::rig::clip::Clip;
use crate::rig::role_detection::detect_roles;
use crate::rig::roles::{RoleMap, RoleTable, wrists_from_end_sites};
use crate::rig::topology_roles::roles_from_topology;

/// The lowest source frame rate a capture may have, Hz (below it, resampling to 60 Hz would
/// invent more than 60 frames from every recorded one).
pub const MIN_SOURCE_FPS: f64 = 1.0;
/// The highest source frame rate a capture may have, Hz (optical systems record up to about
/// 1,000 Hz; an IMU suit like Xsens at 60-240).
pub const MAX_SOURCE_FPS: f64 = 2000.0;

/// File formats Ringside reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum CaptureFormat {
    /// Biovision hierarchy.
    Bvh,
    /// Xsens MVNX XML.
    Mvnx,
    /// glTF 2.0 skinned animation (`.glb`, or `.gltf` with its buffers beside it).
    Gltf,
    /// Binary FBX 7.x skeletal animation.
    Fbx,
}

impl CaptureFormat {
    /// Format from a file extension (`.bvh`, `.mvnx`, `.glb`, `.gltf`, `.fbx`,
    /// case-insensitive).
    #[must_use]
    pub fn from_path(path: &Path) -> Option<Self> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        match ext.as_str() {
            "bvh" => Some(Self::Bvh),
            "mvnx" => Some(Self::Mvnx),
            "glb" | "gltf" => Some(Self::Gltf),
            "fbx" => Some(Self::Fbx),
            _ => None,
        }
    }
}

/// Options of [`load_capture`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LoadOptions {
    /// Rate and unit settings.
    pub normalize: NormalizeOptions,
    /// A user-supplied joint-name map used instead of the built-in ones.
    pub role_map: Option<RoleMap>,
}

/// What happened to a capture on its way in.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ImportReport {
    /// File format.
    pub format: CaptureFormat,
    /// Frame rate of the file, Hz.
    pub source_fps: f64,
    /// Frames of motion in the file.
    pub source_frames: usize,
    /// Frames the header claims (BVH), when different from `source_frames`.
    pub declared_frames: Option<usize>,
    /// Duration in the file, seconds.
    pub source_duration_s: f64,
    /// Frames after resampling.
    pub frames: usize,
    /// Rate after resampling, Hz.
    pub fps: f64,
    /// Duration after resampling, seconds.
    pub duration_s: f64,
    /// The unit decision.
    pub unit: UnitDecision,
    /// The file's up axis and what was done about it.
    pub axes: String,
    /// Recoverable problems.
    pub warnings: Vec<String>,
}

/// A capture ready for every algorithm: canonical clip, roles, report.
#[derive(Clone, Debug)]
pub struct Capture {
    /// The file it came from.
    pub path: PathBuf,
    /// Canonical clip: metres, Y up, `report.fps` Hz.
    pub clip: Clip,
    /// Joint of each role.
    pub roles: RoleTable,
    /// Xsens' own foot contacts resampled to the clip's frames (MVNX only).
    pub xsens_contacts: Option<XsensContacts>,
    /// What the import decided.
    pub report: ImportReport,
}

/// Loads and normalizes a capture file.
pub fn load_capture(path: &Path, options: &LoadOptions) -> Result<Capture, LoadError> {
    let format = CaptureFormat::from_path(path).ok_or_else(|| LoadError::UnknownFormat {
        path: path.to_owned(),
    })?;
    let io_err = |source| LoadError::Io {
        path: path.to_owned(),
        source,
    };
    regular_file(path).map_err(io_err)?;
    match format {
        CaptureFormat::Bvh => {
            let bytes = std::fs::read(path).map_err(io_err)?;
            load_bvh_bytes(path, &bytes, options)
        }
        CaptureFormat::Mvnx => {
            let file = File::open(path).map_err(io_err)?;
            load_mvnx_reader(path, BufReader::with_capacity(1 << 16, file), options)
        }
        CaptureFormat::Gltf => {
            let bytes = std::fs::read(path).map_err(io_err)?;
            load_gltf_bytes(path, &bytes, options)
        }
        CaptureFormat::Fbx => {
            let bytes = std::fs::read(path).map_err(io_err)?;
            load_fbx_bytes(path, &bytes, options)
        }
    }
}

/// Loads a binary FBX capture from bytes (`path` is used in messages only).
pub fn load_fbx_bytes(
    path: &Path,
    bytes: &[u8],
    options: &LoadOptions,
) -> Result<Capture, LoadError> {
    let (clip, warnings, axes) = read_fbx(bytes).map_err(|source| LoadError::Fbx {
        path: path.to_owned(),
        source,
    })?;
    finish(
        path,
        CaptureFormat::Fbx,
        clip,
        None,
        None,
        None,
        axes,
        warnings,
        options,
    )
}

/// Loads a glTF capture from bytes; `path` names it in messages, and its folder holds the
/// buffers a `.gltf` points at.
pub fn load_gltf_bytes(
    path: &Path,
    bytes: &[u8],
    options: &LoadOptions,
) -> Result<Capture, LoadError> {
    let base = path.parent().unwrap_or_else(|| Path::new("."));
    let (clip, warnings) = read_gltf(bytes, base).map_err(|source| LoadError::Gltf {
        path: path.to_owned(),
        source,
    })?;
    finish(
        path,
        CaptureFormat::Gltf,
        clip,
        None,
        None,
        None,
        "Y up (glTF convention)".to_owned(),
        warnings,
        options,
    )
}

/// Loads a capture already read into memory, by its extension (MVNX is parsed from the
/// bytes; [`load_capture`] streams it from the file instead).
pub fn load_bvh_or_mvnx(
    path: &Path,
    bytes: &[u8],
    options: &LoadOptions,
) -> Result<Capture, LoadError> {
    match CaptureFormat::from_path(path) {
        Some(CaptureFormat::Bvh) => load_bvh_bytes(path, bytes, options),
        Some(CaptureFormat::Mvnx) => load_mvnx_reader(path, bytes, options),
        Some(CaptureFormat::Gltf) => load_gltf_bytes(path, bytes, options),
        Some(CaptureFormat::Fbx) => load_fbx_bytes(path, bytes, options),
        None => Err(LoadError::UnknownFormat {
            path: path.to_owned(),
        }),
    }
}

/// Loads a BVH capture from bytes (`path` is used in messages only).
pub fn load_bvh_bytes(
    path: &Path,
    bytes: &[u8],
    options: &LoadOptions,
) -> Result<Capture, LoadError> {
    let bvh = parse_bvh(bytes).map_err(|source| LoadError::Bvh {
        path: path.to_owned(),
        source,
    })?;
    let (clip, clip_warnings) = bvh.to_clip();
    let mut warnings = bvh.warnings.clone();
    warnings.extend(clip_warnings);
    let declared = (bvh.declared_frames != clip.frame_count()).then_some(bvh.declared_frames);
    finish(
        path,
        CaptureFormat::Bvh,
        clip,
        None,
        None,
        declared,
        "Y up (BVH convention)".to_owned(),
        warnings,
        options,
    )
}

/// Loads an MVNX capture from any buffered reader (`path` is used in messages only).
pub fn load_mvnx_reader(
    path: &Path,
    reader: impl std::io::BufRead,
    options: &LoadOptions,
) -> Result<Capture, LoadError> {
    let mvnx = read_mvnx(reader).map_err(|source| LoadError::Mvnx {
        path: path.to_owned(),
        source,
    })?;
    finish(
        path,
        CaptureFormat::Mvnx,
        mvnx.clip,
        mvnx.contacts,
        Some(LengthUnit::Metre),
        None,
        "Z up (Xsens); converted to Y up, facing +Z: (x, y, z) = (y, z, x) of the file".to_owned(),
        mvnx.warnings,
        options,
    )
}

#[allow(clippy::too_many_arguments)]
fn finish(
    path: &Path,
    format: CaptureFormat,
    mut clip: Clip,
    contacts: Option<XsensContacts>,
    known_unit: Option<LengthUnit>,
    declared_frames: Option<usize>,
    axes: String,
    mut warnings: Vec<String>,
    options: &LoadOptions,
) -> Result<Capture, LoadError> {
    let target_fps = options.normalize.target_fps;
    if !(target_fps.is_finite() && target_fps > 0.0) {
        return Err(LoadError::BadOptions(format!(
            "target frame rate must be positive, got {target_fps}"
        )));
    }
    let mut roles = detect_roles(&clip.skeleton, options.role_map.as_ref());
    // Names that give no complete body: the hierarchy's shape may (a role map given by the
    // user is never second-guessed).
    if options.role_map.is_none()
        && !roles.missing_required().is_empty()
        && let Some((table, notes)) = roles_from_topology(&clip)
    {
        // Would the End Sites supply the hands? (Tried on the skeleton alone.)
        let mut trial = table.clone();
        let mut scratch = Clip {
            skeleton: clip.skeleton.clone(),
            frame_time_s: clip.frame_time_s,
            rotations: Vec::new(),
            root_positions: Vec::new(),
        };
        wrists_from_end_sites(&mut scratch, &mut trial);
        if trial.missing_required().is_empty() {
            warnings.push(format!(
                "the joint names give no complete body (no {}); roles read from the hierarchy's shape instead",
                roles
                    .missing_required()
                    .iter()
                    .map(ToString::to_string)
                    .collect::<Vec<_>>()
                    .join(", ")
            ));
            warnings.extend(notes);
            roles = table;
        }
    } else if options.role_map.is_none() {
        // Names that give a body: the shape checks them.
        warnings.extend(crate::rig::topology_roles::contradictions(&clip, &roles));
    }
    warnings.extend(wrists_from_end_sites(&mut clip, &mut roles));
    let missing = roles.missing_required();
    if !missing.is_empty() {
        let names: Vec<&str> = clip.skeleton.names().take(40).collect();
        return Err(LoadError::MissingRoles {
            path: path.to_owned(),
            missing,
            map: roles.map_name.clone(),
            joints: names.join(", "),
        });
    }
    // BVH, glTF and FBX (once its axes are applied) say Y is up, but Z-up exports exist: the motion says which way the head is.
    let mut axes = axes;
    if matches!(
        format,
        CaptureFormat::Bvh | CaptureFormat::Gltf | CaptureFormat::Fbx
    ) && let Some(up) = detect_up_axis(&clip, &roles)
        && up.up != glam::Vec3::Y
    {
        rotate_clip(
            &mut clip,
            glam::Quat::from_rotation_arc(up.up, glam::Vec3::Y),
        );
        axes = format!(
            "{} up in the file (over the take the head is above the feet along {}, {:.0} % of the way); turned to Y up",
            up.name,
            up.name,
            up.share * 100.0
        );
    }
    let source_fps = clip.fps();
    if !(MIN_SOURCE_FPS..=MAX_SOURCE_FPS).contains(&source_fps) {
        return Err(LoadError::FrameRate {
            path: path.to_owned(),
            frame_time_s: clip.frame_time_s,
            min_fps: MIN_SOURCE_FPS,
            max_fps: MAX_SOURCE_FPS,
        });
    }
    let source_frames = clip.frame_count();
    let source_duration_s = clip.duration_s();
    let unit = decide_unit_checked(
        rest_height(&clip),
        bone_height(&clip, &roles),
        options.normalize.unit,
        known_unit,
    );
    if !(1.0..=2.5).contains(&unit.standing_height_m) {
        warnings.push(format!(
            "standing height {:.2} m is outside 1.0-2.5 m; check the unit ({})",
            unit.standing_height_m, unit.reason
        ));
    }
    scale_clip(&mut clip, unit.metres_per_unit);
    let clip = resample(&clip, target_fps);
    warnings.extend(crate::rig::roles::sides_contradicted(&clip, &roles));
    // The unit came from the bones; the root's translation may be in another one.
    if let Some(s) = crate::io::normalize::root_translation_scale(&clip, &roles)
        && !(0.5..=2.0).contains(&s)
    {
        warnings.push(format!(
            "the standing foot holds still only if the root's translation is scaled by {s:.3}: the file may store the root's motion in another unit than its bones (the unit, {}, is the bones')",
            unit.unit.symbol()
        ));
    }
    let xsens_contacts = contacts.map(|c| {
        let width = c.labels.len();
        let mut flags = Vec::with_capacity(clip.frame_count() * width);
        for i in 0..clip.frame_count() {
            let s = nearest_source_frame(i, target_fps, 1.0 / source_fps, source_frames);
            flags.extend_from_slice(&c.flags[s * width..(s + 1) * width]);
        }
        XsensContacts {
            labels: c.labels,
            flags,
        }
    });
    let report = ImportReport {
        format,
        source_fps,
        source_frames,
        declared_frames,
        source_duration_s,
        frames: clip.frame_count(),
        fps: target_fps,
        duration_s: clip.duration_s(),
        unit,
        axes,
        warnings,
    };
    debug_assert!(clip.is_consistent());
    Ok(Capture {
        path: path.to_owned(),
        clip,
        roles,
        xsens_contacts,
        report,
    })
}
