//! `ringside inspect`: load capture files and print what the import found and decided.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use ringside_core::io::normalize::LengthUnit;
use ringside_core::rig::roles::JointRole;
use ringside_core::{Capture, LoadError, load_capture};
use serde::Serialize;

use crate::error_text::chain_text;

/// Arguments of `ringside inspect`.
#[derive(Debug, Args)]
pub struct InspectArgs {
    /// Capture files (.bvh, .mvnx, .glb, .gltf, .fbx).
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
    /// Force the length unit (m, cm, mm, in, cmu) instead of detecting it.
    #[arg(long, value_parser = parse_unit)]
    pub unit: Option<LengthUnit>,
    /// A JSON joint-name map (`{"JointName": "LeftHand", ...}`) to use instead of the built-in ones.
    #[arg(long)]
    pub roles: Option<PathBuf>,
}

fn parse_unit(text: &str) -> Result<LengthUnit, String> {
    LengthUnit::parse(text).ok_or_else(|| format!("unknown unit `{text}` (m, cm, mm, in, cmu)"))
}

#[derive(Serialize)]
struct FileReport<'a> {
    file: String,
    ok: bool,
    #[serde(skip_serializing_if = "Option::is_none")]
    error: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    joints: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    root: Option<&'a str>,
    #[serde(skip_serializing_if = "Option::is_none")]
    role_map: Option<&'a str>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    roles_found: Vec<(String, &'a str)>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    roles_missing: Vec<String>,
    /// For each role found: the joint and why it took the role.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    roles_why: Vec<(String, String, String)>,
    #[serde(skip_serializing_if = "Option::is_none")]
    import: Option<&'a ringside_core::ImportReport>,
}

/// Why `joint` took `role` in `c`: the End Site taken as the wrist, the name as the map
/// lists it, or the side and part read from the normalized name.
fn why(c: &Capture, joint: usize) -> String {
    let joints = &c.clip.skeleton.joints;
    let name = joints[joint].name.as_str();
    let parent = joints[joint].parent.map(|p| joints[p].name.as_str());
    if joints[joint].channels.is_empty()
        && let Some(forearm) = parent
        && name == format!("{forearm}_wrist")
    {
        return format!("the End Site of the forearm `{forearm}` (no hand joint)");
    }
    if c.roles.map_name == ringside_core::rig::topology_roles::TOPOLOGY_MAP {
        return "its place in the hierarchy (limb pairs, the two longest bones of each limb; sides from the motion)".to_owned();
    }
    if c.roles.map_name == ringside_core::rig::name_roles::NAMES_MAP {
        let parts = ringside_core::rig::name_roles::name_parts(name);
        let side = match parts.left {
            Some(true) => "left",
            Some(false) => "right",
            None => "central",
        };
        return format!("its name: side {side}, part `{}`", parts.part);
    }
    format!("`{name}` in the {} map", c.roles.map_name)
}

fn roles_why(c: &Capture) -> Vec<(String, String, String)> {
    c.roles
        .found()
        .map(|(r, j)| {
            (
                r.to_string(),
                c.clip.skeleton.joints[j].name.clone(),
                why(c, j),
            )
        })
        .collect()
}

/// Runs `ringside inspect`.
pub fn run(args: &InspectArgs) -> anyhow::Result<ExitCode> {
    let mut options = super::load_options(args.roles.as_deref())?;
    options.normalize.unit = args.unit;
    let results: Vec<(PathBuf, Result<Capture, LoadError>)> = args
        .files
        .iter()
        .map(|f| (f.clone(), load_capture(f, &options)))
        .collect();
    let all_ok = results.iter().all(|(_, r)| r.is_ok());
    // Loader warnings also go to stderr (the report below repeats them), so a script that
    // reads only stderr still learns that a file was cut off.
    for (path, result) in &results {
        if let Ok(capture) = result {
            for w in &capture.report.warnings {
                eprintln!("warning: {}: {w}", path.display());
            }
        }
    }
    if args.json {
        let reports: Vec<FileReport<'_>> = results.iter().map(|(p, r)| report(p, r)).collect();
        println!("{}", serde_json::to_string_pretty(&reports)?);
    } else {
        for (_, result) in &results {
            match result {
                Ok(capture) => print_text(capture),
                // Refusals go to stderr like every command's; the report of the files that
                // loaded stays on stdout.
                Err(message) => eprintln!("error: {}", chain_text(message)),
            }
        }
    }
    Ok(if all_ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}

fn report<'a>(path: &std::path::Path, result: &'a Result<Capture, LoadError>) -> FileReport<'a> {
    match result {
        Err(message) => FileReport {
            file: path.display().to_string(),
            ok: false,
            error: Some(chain_text(message)),
            joints: None,
            root: None,
            role_map: None,
            roles_found: Vec::new(),
            roles_missing: Vec::new(),
            roles_why: Vec::new(),
            import: None,
        },
        Ok(c) => FileReport {
            file: path.display().to_string(),
            ok: true,
            error: None,
            joints: Some(c.clip.joint_count()),
            root: c.clip.skeleton.joints.first().map(|j| j.name.as_str()),
            role_map: Some(c.roles.map_name.as_str()),
            roles_found: c
                .roles
                .found()
                .map(|(r, j)| (r.to_string(), c.clip.skeleton.joints[j].name.as_str()))
                .collect(),
            roles_missing: missing_optional(c),
            roles_why: roles_why(c),
            import: Some(&c.report),
        },
    }
}

fn missing_optional(c: &Capture) -> Vec<String> {
    JointRole::ALL
        .iter()
        .filter(|r| c.roles.get(**r).is_none())
        .map(ToString::to_string)
        .collect()
}

fn print_text(c: &Capture) {
    let r = &c.report;
    println!("{}", c.path.display());
    println!("  format      {:?}", r.format);
    println!(
        "  joints      {} (root {}), names matched by the {} map",
        c.clip.joint_count(),
        c.clip
            .skeleton
            .joints
            .first()
            .map_or("-", |j| j.name.as_str()),
        c.roles.map_name
    );
    let found: Vec<String> = c
        .roles
        .found()
        .map(|(role, j)| format!("{role}={}", c.clip.skeleton.joints[j].name))
        .collect();
    println!("  roles found {}", found.join(" "));
    // Where a role came from other than one known table, say so per role.
    if c.roles.map_name == ringside_core::rig::name_roles::NAMES_MAP
        || c.clip
            .skeleton
            .joints
            .iter()
            .any(|j| j.name.ends_with("_wrist"))
    {
        for (role, joint, reason) in roles_why(c) {
            println!("    {role:<14} {joint:<24} {reason}");
        }
    }
    let missing = missing_optional(c);
    println!(
        "  roles missing {}",
        if missing.is_empty() {
            "none".to_owned()
        } else {
            format!("{} (optional)", missing.join(", "))
        }
    );
    println!(
        "  source      {} frames at {:.3} Hz, {:.3} s{}",
        r.source_frames,
        r.source_fps,
        r.source_duration_s,
        r.declared_frames
            .map(|d| format!(" (header says {d})"))
            .unwrap_or_default()
    );
    println!(
        "  resampled   {} frames at {:.0} Hz, {:.3} s",
        r.frames, r.fps, r.duration_s
    );
    println!(
        "  units       {} ({} m per unit): {}",
        r.unit.unit.symbol(),
        r.unit.metres_per_unit,
        r.unit.reason
    );
    println!("  height      {:.3} m standing", r.unit.standing_height_m);
    println!("  axes        {}", r.axes);
    if let Some(contacts) = &c.xsens_contacts {
        println!(
            "  contacts    Xsens footContacts: {}",
            contacts.labels.join(", ")
        );
    }
    for w in &r.warnings {
        println!("  warning     {w}");
    }
}
