//! Shared helpers of Ringside's end-to-end tests: where the real captures are, and a
//! skip message when they are not.
//!
//! The test files under `tests/` exercise the crates together: import of every real capture,
//! differential tests against `bvh_anim`, the bad-input corpus, and later the whole pipeline.

use std::path::PathBuf;

/// Set (to anything but `0`) where the real captures must be present, as in CI: a test that
/// needs them then fails instead of skipping.
pub const REQUIRE_MOCAP_VAR: &str = "RINGSIDE_REQUIRE_MOCAP";

/// The folder of real captures (`../shared/mocap` beside the repository), if present.
/// Prints a skip message and returns `None` when it is missing.
///
/// # Panics
/// When it is missing and [`REQUIRE_MOCAP_VAR`] is set: CI must not pass by skipping.
#[must_use]
pub fn mocap_dir(test: &str) -> Option<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/mocap");
    if dir.is_dir() {
        return Some(dir);
    }
    let why = format!(
        "{test}: {} is missing (real captures live beside the repository)",
        dir.display()
    );
    assert!(
        std::env::var(REQUIRE_MOCAP_VAR).map_or(true, |v| v == "0"),
        "{why}, and {REQUIRE_MOCAP_VAR} says they must be there"
    );
    eprintln!("skipping {why}");
    None
}

/// One real capture by file name, or `None` (with a skip message) when the folder is absent.
///
/// # Panics
/// As [`mocap_dir`]; also when the folder is there without the file and
/// [`REQUIRE_MOCAP_VAR`] is set.
#[must_use]
pub fn mocap_file(test: &str, name: &str) -> Option<PathBuf> {
    let path = mocap_dir(test)?.join(name);
    if path.is_file() {
        return Some(path);
    }
    assert!(
        std::env::var(REQUIRE_MOCAP_VAR).map_or(true, |v| v == "0"),
        "{test}: {} is missing, and {REQUIRE_MOCAP_VAR} says it must be there",
        path.display()
    );
    eprintln!("skipping {test}: {} is missing", path.display());
    None
}

/// A new, empty folder of its own under the system's temporary folder, named after `what`
/// (`ringside-WHAT-` and a random suffix): tests running at once, or a run after a crashed
/// one, never share a folder. The folder stays after the test (tests remove what they
/// made; a failed test leaves its files to look at).
///
/// # Panics
/// When the temporary folder cannot be written.
#[must_use]
pub fn temp_folder(what: &str) -> PathBuf {
    tempfile::Builder::new()
        .prefix(&format!("ringside-{what}-"))
        .tempdir()
        .expect("a folder in the system's temporary folder")
        .keep()
}

/// A synthesized take and the automatic labels of its clean clip at the default settings:
/// the fixture the end-to-end tests build their datasets and models from.
pub struct AnnotatedTake {
    /// The take (clip with suit artifacts, clean clip, roles, truth).
    pub synth: ringside_core::synth::SynthTake,
    /// Foot contacts of the clean clip.
    pub contacts: ringside_core::cleanup::contacts::ContactTrack,
    /// Its punch and step labels.
    pub labels: Vec<ringside_core::annotate::Label>,
}

/// `minutes` of synthesized sparring from `seed`, annotated at the default settings.
///
/// # Panics
/// When synthesis or annotation fails (the defaults are valid).
#[must_use]
pub fn annotated_take(minutes: f64, seed: u64) -> AnnotatedTake {
    use ringside_core::synth::{SynthParams, synthesize};
    let synth = synthesize(&SynthParams {
        minutes,
        seed,
        ..SynthParams::default()
    })
    .expect("the synthesizer's defaults are valid");
    let (contacts, labels) = ringside_core::annotate::auto_annotate(
        &synth.clean,
        &synth.roles,
        &ringside_core::cleanup::contacts::ContactParams::default(),
        &ringside_core::annotate::AnnotationParams::default(),
    )
    .expect("the annotation defaults are valid");
    AnnotatedTake {
        synth,
        contacts,
        labels,
    }
}

/// The repository root.
#[must_use]
pub fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// A private copy of the shipped sample take, `take.bvh` in a new folder of its own
/// ([`temp_folder`] named after `what`): a test may write beside it (its take file, models)
/// without touching the repository's copy.
///
/// # Panics
/// When the sample cannot be copied.
#[must_use]
pub fn sample_copy(what: &str) -> PathBuf {
    let path = temp_folder(what).join("take.bvh");
    std::fs::copy(repo_root().join("sample_data/sparring_2min.bvh"), &path)
        .expect("a copy of the sample take");
    path
}

/// A global allocator that counts live heap bytes per thread and remembers the peak, so a
/// test measures only its own allocations even when tests run in parallel. A test binary
/// that bounds memory installs it:
/// `#[global_allocator] static A: ringside_tests::peak::PeakCounter = ringside_tests::peak::PeakCounter;`
pub mod peak {
    use std::alloc::{GlobalAlloc, Layout, System};
    use std::cell::Cell;

    /// The counting allocator.
    pub struct PeakCounter;

    thread_local! {
        static LIVE: Cell<usize> = const { Cell::new(0) };
        static PEAK: Cell<usize> = const { Cell::new(0) };
    }

    #[allow(unsafe_code)]
    // SAFETY: forwards to the system allocator unchanged; only counts sizes.
    unsafe impl GlobalAlloc for PeakCounter {
        unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
            let _ = LIVE.try_with(|l| {
                let v = l.get() + layout.size();
                l.set(v);
                let _ = PEAK.try_with(|p| p.set(p.get().max(v)));
            });
            // SAFETY: same contract as the caller's.
            unsafe { System.alloc(layout) }
        }
        unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
            let _ = LIVE.try_with(|l| l.set(l.get().saturating_sub(layout.size())));
            // SAFETY: same contract as the caller's.
            unsafe { System.dealloc(ptr, layout) }
        }
    }

    /// Peak bytes allocated on this thread (above what was live before) while running `f`;
    /// 0 unless [`PeakCounter`] is the global allocator.
    pub fn peak_during<T>(f: impl FnOnce() -> T) -> (T, usize) {
        let base = LIVE.with(Cell::get);
        PEAK.with(|p| p.set(base));
        let out = f();
        (out, PEAK.with(Cell::get) - base)
    }
}

/// Mutants of good files for the mutation tests: byte-level (truncations, flipped bytes) and
/// field-level for JSON (every field replaced by values of the wrong size, sign or type, and
/// unknown keys).
pub mod mutate {
    use serde_json::Value;

    /// Byte-level mutants of `good`: truncations at evenly spaced offsets and flipped bytes.
    #[must_use]
    pub fn byte_mutants(good: &[u8]) -> Vec<(String, Vec<u8>)> {
        let mut out = Vec::new();
        let n = good.len();
        for i in 0..=24 {
            let at = i * n / 25;
            out.push((format!("cut at byte {at}"), good[..at].to_vec()));
        }
        for i in 0..24 {
            let at = (i * 7919 + 13) % n;
            for b in [b'9', b'-', b'"', 0xFF] {
                let mut m = good.to_vec();
                m[at] = b;
                out.push((format!("byte {at} set to {b:#x}"), m));
            }
        }
        out
    }

    /// Paths to the leaves of a JSON value (arrays: first, middle and last element only).
    fn leaf_paths(v: &Value, path: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
        match v {
            Value::Object(map) => {
                out.push(path.clone());
                for (k, child) in map {
                    path.push(k.clone());
                    leaf_paths(child, path, out);
                    path.pop();
                }
            }
            Value::Array(items) => {
                out.push(path.clone());
                let n = items.len();
                let mut picked = vec![0, n / 2, n.saturating_sub(1)];
                picked.dedup();
                for i in picked.into_iter().filter(|&i| i < n) {
                    path.push(i.to_string());
                    leaf_paths(&items[i], path, out);
                    path.pop();
                }
            }
            _ => out.push(path.clone()),
        }
    }

    fn at_path<'a>(v: &'a mut Value, path: &[String]) -> &'a mut Value {
        path.iter().fold(v, |v, key| match v {
            Value::Array(items) => &mut items[key.parse::<usize>().expect("an array index")],
            other => &mut other[key.as_str()],
        })
    }

    /// The values every field is set to by [`json_mutants`]: huge, f32-overflowing,
    /// negative, zero, fractional and wrong-typed.
    #[must_use]
    pub fn hostile_values() -> Vec<Value> {
        vec![
            serde_json::json!(1e308),
            serde_json::json!(1e39),
            serde_json::json!(-1),
            serde_json::json!(0),
            serde_json::json!(0.5),
            serde_json::json!(u64::MAX),
            serde_json::json!("x"),
            Value::Null,
            serde_json::json!([]),
        ]
    }

    /// Field-level mutants of a JSON document: every leaf (and container) replaced by each
    /// of [`hostile_values`]; every object given an unknown key.
    #[must_use]
    pub fn json_mutants(good: &Value) -> Vec<(String, Value)> {
        json_mutants_with(good, &hostile_values())
    }

    /// Field-level mutants with the given replacement values.
    #[must_use]
    pub fn json_mutants_with(good: &Value, replacements: &[Value]) -> Vec<(String, Value)> {
        let mut paths = Vec::new();
        leaf_paths(good, &mut Vec::new(), &mut paths);
        let mut out = Vec::new();
        for path in &paths {
            let name = path.join(".");
            for r in replacements {
                let mut m = good.clone();
                *at_path(&mut m, path) = r.clone();
                out.push((format!("`{name}` = {r}"), m));
            }
            let mut m = good.clone();
            if let Value::Object(map) = at_path(&mut m, path) {
                map.insert("typo_key".to_owned(), serde_json::json!(1));
                out.push((format!("`{name}` with an unknown key"), m));
            }
        }
        out
    }
}

/// A program a test runs (named by the environment variable `var`, else `default`) when
/// `program probe...` succeeds here; else `None` with a skip message.
///
/// # Panics
/// When it does not run and `require_var` is set (to anything but `0`): CI must not pass
/// by skipping.
#[must_use]
pub fn external_tool(
    test: &str,
    var: &str,
    default: &str,
    probe: &[&str],
    require_var: &str,
) -> Option<PathBuf> {
    let program = PathBuf::from(std::env::var(var).unwrap_or_else(|_| default.into()));
    let runs = std::process::Command::new(&program)
        .args(probe)
        .output()
        .is_ok_and(|o| o.status.success());
    if runs {
        return Some(program);
    }
    let why = format!(
        "{test}: `{} {}` does not run here (set {var})",
        program.display(),
        probe.join(" ")
    );
    assert!(
        std::env::var(require_var).map_or(true, |v| v == "0"),
        "{why}, and {require_var} says it must"
    );
    eprintln!("skipping {why}");
    None
}

/// Running an exported ONNX model in ONNX Runtime beside Ringside's predictor, through
/// `tests/python/onnx_parity.py`.
pub mod onnx_check {
    use std::path::{Path, PathBuf};

    use ringside_trainer::model::Model;

    /// The Python with `onnx` and `onnxruntime` (default `python3`).
    pub const PYTHON_VAR: &str = "RINGSIDE_ONNX_PYTHON";
    /// Set (to anything but `0`) where the ONNX check must run, as in CI.
    pub const REQUIRE_VAR: &str = "RINGSIDE_REQUIRE_ONNX";

    /// The Python to run the check with, or `None` (with a skip message) when none here
    /// imports `onnx` and `onnxruntime`.
    ///
    /// # Panics
    /// When there is none and [`REQUIRE_VAR`] is set.
    #[must_use]
    pub fn python(test: &str) -> Option<PathBuf> {
        super::external_tool(
            test,
            PYTHON_VAR,
            "python3",
            &["-c", "import onnx, onnxruntime, numpy"],
            REQUIRE_VAR,
        )
    }

    /// Writes `model` as `folder/model.onnx`, the first `rows` rows of `x` and `g` (raw,
    /// row-major) and the predictor's outputs for them as `.npy` beside it.
    ///
    /// # Panics
    /// When a file cannot be written.
    pub fn write_case(model: &Model, x: &[f32], g: &[f32], rows: usize, folder: &Path) {
        use ringside_core::io::npy::write_npy;
        let d = model.network.dims;
        let (x, g) = (&x[..rows * d.x], &g[..rows * d.g]);
        let (y, alpha) = model.predictor().predict_rows(x, g);
        ringside_trainer::export::onnx::write_onnx(model, &folder.join("model.onnx"))
            .expect("the ONNX file is written");
        for (name, data, cols) in [
            ("x", x, d.x),
            ("g", g, d.g),
            ("y", y.as_slice(), d.y),
            ("alpha", alpha.as_slice(), d.experts),
        ] {
            let mut file = std::io::BufWriter::new(
                std::fs::File::create(folder.join(format!("{name}.npy"))).expect("created"),
            );
            write_npy(&mut file, data, rows, cols).expect("written");
        }
    }

    /// Runs the check on a folder made by [`write_case`] with ONNX Runtime on `threads`
    /// threads; its JSON report.
    ///
    /// # Panics
    /// When the script fails (the ONNX checker refuses the file, ONNX Runtime cannot run it).
    #[must_use]
    pub fn run(python: &Path, folder: &Path, threads: usize) -> serde_json::Value {
        let script = super::repo_root().join("tests/python/onnx_parity.py");
        let out = std::process::Command::new(python)
            .arg(&script)
            .arg(folder)
            .arg(threads.to_string())
            .output()
            .expect("python runs");
        assert!(
            out.status.success(),
            "{} failed:\n{}",
            script.display(),
            String::from_utf8_lossy(&out.stderr)
        );
        serde_json::from_slice(&out.stdout).expect("the script prints one JSON object")
    }
}

/// Captures written by other tools: Blender (headless) converting the sample, and the
/// checks that a broken file is refused naming it.
pub mod scene_files {
    use std::path::{Path, PathBuf};

    use ringside_core::io::capture::{LoadOptions, load_capture};
    use ringside_core::kinematics::fk::world_positions;
    use ringside_core::rig::clip::Clip;

    /// The Blender to run (default `blender`).
    pub const BLENDER_VAR: &str = "RINGSIDE_BLENDER";
    /// Set where the Blender checks must run, as in CI.
    pub const REQUIRE_BLENDER_VAR: &str = "RINGSIDE_REQUIRE_BLENDER";

    /// Blender, or `None` (with a skip message) where it does not run.
    ///
    /// # Panics
    /// When it does not run and [`REQUIRE_BLENDER_VAR`] is set.
    #[must_use]
    pub fn blender(test: &str) -> Option<PathBuf> {
        super::external_tool(
            test,
            BLENDER_VAR,
            "blender",
            &["--version"],
            REQUIRE_BLENDER_VAR,
        )
    }

    /// The sample (its first `frames` frames, or all) converted by Blender
    /// (`tests/python/blender_convert.py`) into `STEM.glb` and `STEM.fbx` in a new folder:
    /// (the folder, STEM), or `None` where Blender does not run.
    ///
    /// # Panics
    /// When Blender fails.
    #[must_use]
    pub fn sample_through_blender(test: &str, frames: Option<usize>) -> Option<(PathBuf, PathBuf)> {
        let blender = blender(test)?;
        let folder = super::temp_folder("from-blender");
        let stem = folder.join("sample");
        let out = std::process::Command::new(&blender)
            .args(["--background", "--factory-startup", "--python"])
            .arg(super::repo_root().join("tests/python/blender_convert.py"))
            .arg("--")
            .arg(super::repo_root().join("sample_data/sparring_2min.bvh"))
            .arg(&stem)
            .args(frames.map(|f| f.to_string()))
            .output()
            .expect("blender runs");
        assert!(
            String::from_utf8_lossy(&out.stdout).contains("CONVERTED"),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        Some((folder, stem))
    }

    /// Each role found with its joint's name (indices differ between formats).
    #[must_use]
    pub fn role_names(capture: &ringside_core::Capture) -> Vec<(ringside_core::JointRole, String)> {
        capture
            .roles
            .found()
            .map(|(role, j)| (role, capture.clip.skeleton.joints[j].name.clone()))
            .collect()
    }

    /// The largest distance between the joints of two clips of one skeleton over every frame,
    /// metres (joints matched by name; `b` may have more).
    ///
    /// # Panics
    /// When their frame counts differ or `b` lacks a joint of `a`.
    #[must_use]
    pub fn largest_distance(a: &Clip, b: &Clip) -> f64 {
        assert_eq!(a.frame_count(), b.frame_count());
        let (pa, pb) = (world_positions(a), world_positions(b));
        let (na, nb) = (a.joint_count(), b.joint_count());
        let index: Vec<usize> = a
            .skeleton
            .joints
            .iter()
            .map(|j| {
                b.skeleton
                    .index_of(&j.name)
                    .unwrap_or_else(|| panic!("no joint {}", j.name))
            })
            .collect();
        let mut worst = 0.0_f32;
        for f in 0..a.frame_count() {
            for (j, &k) in index.iter().enumerate() {
                worst = worst.max(pa[f * na + j].distance(pb[f * nb + k]));
            }
        }
        f64::from(worst)
    }

    /// Writes `bytes` as `folder/name` and asserts that loading it fails with a message
    /// naming the file and saying `says`.
    ///
    /// # Panics
    /// When it loads, or the message lacks either.
    pub fn assert_refused(folder: &Path, name: &str, bytes: &[u8], says: &str) {
        let path = folder.join(name);
        std::fs::write(&path, bytes).expect("written");
        let err = load_capture(&path, &LoadOptions::default())
            .map(|_| ())
            .expect_err("refused")
            .to_string();
        assert!(
            err.contains(&path.display().to_string()) && err.contains(says),
            "{name}: {err}"
        );
    }
}
