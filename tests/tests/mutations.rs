//! Mutation tests over every file kind a later step relies on: model files, dataset folders
//! (header and `.npy` matrices) and params files. Each good file is truncated at many
//! offsets, has bytes flipped, and (for JSON) every kind of field replaced by huge,
//! non-finite-in-f32, negative, zero and wrong-typed values or given an unknown key. Every
//! mutant either loads and then works in the step that reads it (a model drives the
//! controller, a dataset trains), or is refused with an error that names the file; none
//! panics, and none allocates more than a bounded amount while loading.

// Fixtures and mutators outside the #[test] functions: a failed unwrap is the test failing.
#![allow(clippy::unwrap_used)]

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use glam::Vec3;
use ringside_core::annotate::{AnnotationParams, auto_annotate};
use ringside_core::cleanup::CleanupParams;
use ringside_core::cleanup::contacts::ContactParams;
use ringside_core::features::dataset::{
    DatasetParams, EdgeMode, LabelledClip, RecordedTake, dataset_from_takes, load_dataset,
    save_dataset,
};
use ringside_core::io::npy::write_npy;
use ringside_trainer::controller::{ControlInput, Controller, ControllerState};
use ringside_trainer::model::Model;
use ringside_trainer::train::{Flow, TrainConfig, TrainingData, train};
use serde_json::Value;

#[global_allocator]
static ALLOCATOR: ringside_tests::peak::PeakCounter = ringside_tests::peak::PeakCounter;

use ringside_tests::mutate::{byte_mutants, json_mutants};
use ringside_tests::peak::peak_during;

/// Loading any mutant may take this much heap at most (the good files are a few hundred
/// kilobytes; a loader that trusts a count in the file would ask for gigabytes).
const LOAD_PEAK_BOUND: usize = 64 << 20;

struct Fixture {
    dir: PathBuf,
    synth: ringside_core::synth::SynthTake,
    contacts: ringside_core::cleanup::contacts::ContactTrack,
    labels: Vec<ringside_core::annotate::Label>,
    take: RecordedTake,
    parents: Vec<Option<usize>>,
    model_bytes: Vec<u8>,
}

/// A short synthesized take, its dataset folder and a tiny model trained on it.
fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let dir = ringside_tests::temp_folder("mutations");
        let ringside_tests::AnnotatedTake {
            synth,
            contacts,
            labels,
        } = ringside_tests::annotated_take(0.3, 77);
        let labelled = LabelledClip {
            name: "synth",
            clip: &synth.clean,
            roles: &synth.roles,
            contacts: &contacts,
            labels: &labels,
            fingerprint: None,
        };
        let dataset = dataset_from_takes(&[labelled], &DatasetParams::default()).unwrap();
        save_dataset(&dir.join("good_dataset"), &dataset).unwrap();
        let data = TrainingData::from_dataset(&dataset).unwrap();
        let model = train(&tiny_config(), &dataset.header, &data, None, |_| {
            Flow::Continue
        })
        .unwrap();
        let model_path = dir.join("good.safetensors");
        model.save(&model_path).unwrap();
        Fixture {
            take: labelled.recorded(EdgeMode::Skip).unwrap(),
            parents: synth.clean.skeleton.parents(),
            model_bytes: std::fs::read(&model_path).unwrap(),
            dir,
            contacts,
            labels,
            synth,
        }
    })
}

fn tiny_config() -> TrainConfig {
    TrainConfig {
        experts: 2,
        hidden: 8,
        gating_hidden: 4,
        epochs: 1,
        ..TrainConfig::quick()
    }
}

/// Runs every mutant through `check`, which returns `Err(message)` for a refusal and
/// `Ok(())` for a mutant that loaded and worked; collects panics, refusals that do not
/// name `file`, and loads above the memory bound.
fn run_all(
    kind: &str,
    file: &str,
    mutants: &[(String, Vec<u8>)],
    check: impl Fn(&[u8]) -> Result<(), String>,
) {
    let mut failures = Vec::new();
    let (mut refused, mut loaded) = (0, 0);
    for (what, bytes) in mutants {
        let (result, peak) = peak_during(|| catch_unwind(AssertUnwindSafe(|| check(bytes))));
        match result {
            Err(panic) => {
                let message = panic
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| panic.downcast_ref::<&str>().map(|s| (*s).to_owned()))
                    .unwrap_or_default();
                failures.push(format!("{what}: panicked: {message}"));
            }
            Ok(Err(message)) => {
                refused += 1;
                if !message.contains(file) {
                    failures.push(format!(
                        "{what}: the refusal does not name {file}: {message}"
                    ));
                }
            }
            Ok(Ok(())) => loaded += 1,
        }
        if peak > LOAD_PEAK_BOUND {
            failures.push(format!("{what}: {peak} bytes at peak"));
        }
    }
    println!(
        "{kind}: {} mutants, {refused} refused naming {file}, {loaded} loaded and worked",
        mutants.len()
    );
    assert!(
        failures.is_empty(),
        "{kind}: {} of {} mutants failed:\n{}",
        failures.len(),
        mutants.len(),
        failures.join("\n")
    );
    assert!(refused > 0, "{kind}: no mutant was refused");
}

/// A model file's safetensors header (JSON) and the rest, and back.
fn split_safetensors(bytes: &[u8]) -> (Value, &[u8]) {
    let n = usize::try_from(u64::from_le_bytes(bytes[..8].try_into().unwrap())).unwrap();
    (
        serde_json::from_slice(&bytes[8..8 + n]).unwrap(),
        &bytes[8 + n..],
    )
}

fn join_safetensors(header: &Value, body: &[u8]) -> Vec<u8> {
    let mut json = serde_json::to_vec(header).unwrap();
    while !json.len().is_multiple_of(8) {
        json.push(b' ');
    }
    let mut out = (json.len() as u64).to_le_bytes().to_vec();
    out.extend_from_slice(&json);
    out.extend_from_slice(body);
    out
}

/// Loads a model file and, when it loads, drives the controller with it for a few frames of
/// stepping and punching.
fn drive(path: &Path) -> Result<(), String> {
    let f = fixture();
    let model = Model::load(path).map_err(|e| e.to_string())?;
    let layout = &model.header.dataset.layout;
    let (state, _) = ControllerState::start_at(&f.take, layout, 0)
        .map_err(|e| format!("{}: {e}", path.display()))?;
    let mut c = Controller::new(&model, state, &f.parents, 1)
        .map_err(|e| format!("{}: {e}", path.display()))?;
    for i in 0..12 {
        let pose = c.pose().clone();
        let target = pose.positions[0] + Vec3::new(0.0, 0.5, 0.5);
        c.step(&ControlInput {
            velocity: Vec3::new(0.0, 0.0, 0.5),
            punch: (i == 2).then_some((i % 2, target)),
            facing: None,
        });
    }
    Ok(())
}

#[test]
fn mutated_model_files_load_and_drive_or_are_refused_by_name() {
    let f = fixture();
    let path = f.dir.join("mutant.safetensors");
    let write_and_drive = |bytes: &[u8]| {
        std::fs::write(&path, bytes).unwrap();
        drive(&path)
    };
    // The good model drives.
    write_and_drive(&f.model_bytes).expect("the good model drives");

    let mut mutants = byte_mutants(&f.model_bytes);
    // Every field of the model's own metadata, inside the safetensors header.
    let (header, body) = split_safetensors(&f.model_bytes);
    let metadata: Value =
        serde_json::from_str(header["__metadata__"]["ringside"].as_str().unwrap()).unwrap();
    for (what, m) in json_mutants(&metadata) {
        let mut h = header.clone();
        h["__metadata__"]["ringside"] = Value::String(m.to_string());
        mutants.push((format!("metadata {what}"), join_safetensors(&h, body)));
    }
    // Tensor entries: shapes, offsets and dtypes.
    let tensor = header
        .as_object()
        .unwrap()
        .keys()
        .find(|k| *k != "__metadata__")
        .unwrap()
        .clone();
    for (field, value) in [
        ("shape", serde_json::json!([u64::MAX, 2])),
        ("shape", serde_json::json!([0])),
        ("data_offsets", serde_json::json!([0, u64::MAX])),
        ("data_offsets", serde_json::json!([8, 4])),
        ("dtype", serde_json::json!("F64")),
    ] {
        let mut h = header.clone();
        h[&tensor][field] = value.clone();
        mutants.push((
            format!("tensor {tensor} {field} = {value}"),
            join_safetensors(&h, body),
        ));
    }
    run_all(
        "model file",
        "mutant.safetensors",
        &mutants,
        write_and_drive,
    );
}

#[test]
fn mutated_dataset_folders_train_or_are_refused_by_name() {
    let f = fixture();
    let good = f.dir.join("good_dataset");
    let mutant = f.dir.join("mutant_dataset");
    let copy_good = || {
        std::fs::create_dir_all(&mutant).unwrap();
        for entry in std::fs::read_dir(&good).unwrap() {
            let entry = entry.unwrap();
            std::fs::copy(entry.path(), mutant.join(entry.file_name())).unwrap();
        }
    };
    let train_on = |file: &str, bytes: &[u8]| -> Result<(), String> {
        copy_good();
        std::fs::write(mutant.join(file), bytes).unwrap();
        let dataset = load_dataset(&mutant).map_err(|e| e.to_string())?;
        let data = TrainingData::from_dataset(&dataset)
            .map_err(|e| format!("{}: {e}", mutant.display()))?;
        train(&tiny_config(), &dataset.header, &data, None, |_| {
            Flow::Continue
        })
        .map_err(|e| format!("{}: {e}", mutant.display()))?;
        Ok(())
    };
    train_on(
        "header.json",
        &std::fs::read(good.join("header.json")).unwrap(),
    )
    .expect("the good dataset trains");

    let header_bytes = std::fs::read(good.join("header.json")).unwrap();
    let header: Value = serde_json::from_slice(&header_bytes).unwrap();
    let mut mutants = byte_mutants(&header_bytes);
    mutants.extend(
        json_mutants(&header)
            .into_iter()
            .map(|(what, v)| (what, serde_json::to_vec(&v).unwrap())),
    );
    run_all("dataset header", "mutant_dataset", &mutants, |b| {
        train_on("header.json", b)
    });

    // The matrices: truncations, flipped bytes (NaN and huge values among them), and shape
    // headers that claim more rows than the file holds.
    let npy = std::fs::read(good.join("X_train.npy")).unwrap();
    let mut mutants = byte_mutants(&npy);
    let text = String::from_utf8_lossy(&npy[..128.min(npy.len())]).into_owned();
    if let Some(start) = text.find("'shape': (") {
        let end = start + text[start..].find(')').unwrap();
        for shape in ["'shape': (4611686018427387904, 308", "'shape': (0, 0"] {
            let mut m = npy.clone();
            let replacement = format!("{shape:<width$}", width = end - start);
            if replacement.len() == end - start {
                m[start..end].copy_from_slice(replacement.as_bytes());
                mutants.push((format!("X_train.npy {shape})"), m));
            }
        }
    }
    run_all("dataset matrix", "mutant_dataset", &mutants, |b| {
        train_on("X_train.npy", b)
    });
}

/// A NaN in a matrix is named where it is, not found epochs later as a NaN loss.
#[test]
fn a_nan_in_a_dataset_matrix_is_refused_at_its_row_and_column() {
    let f = fixture();
    let mut d = load_dataset(&f.dir.join("good_dataset")).unwrap();
    let dx = d.header.x_columns.len();
    d.train.x[5 * dx + 7] = f32::NAN;
    let dir = f.dir.join("nan_dataset");
    // The writer refuses it ...
    let message = save_dataset(&dir, &d).unwrap_err().to_string();
    assert!(
        message.contains("X_train.npy: row 5, column 7 is NaN"),
        "{message}"
    );
    // ... and the reader, when another program wrote it.
    d.train.x[5 * dx + 7] = 0.0;
    save_dataset(&dir, &d).unwrap();
    d.train.x[5 * dx + 7] = f32::NAN;
    let mut npy = Vec::new();
    write_npy(&mut npy, &d.train.x, d.header.train_rows, dx).unwrap();
    std::fs::write(dir.join("X_train.npy"), npy).unwrap();
    let message = load_dataset(&dir).unwrap_err().to_string();
    assert!(
        message.contains("X_train.npy: row 5, column 7 is NaN"),
        "{message}"
    );
}

#[test]
fn mutated_params_files_are_checked_field_by_field() {
    for (kind, good) in [
        (
            "cleanup params",
            serde_json::to_value(CleanupParams::default()).unwrap(),
        ),
        (
            "annotation params",
            serde_json::to_value(AnnotationParams::default()).unwrap(),
        ),
        (
            "dataset params",
            serde_json::to_value(DatasetParams::default()).unwrap(),
        ),
    ] {
        let mut mutants = byte_mutants(&serde_json::to_vec_pretty(&good).unwrap());
        mutants.extend(
            json_mutants(&good)
                .into_iter()
                .map(|(what, v)| (what, serde_json::to_vec(&v).unwrap())),
        );
        // As the commands read them, then run: cleanup cleans, annotation labels, dataset
        // settings cut rows. A refusal carries the file name the command adds.
        let f = fixture();
        run_all(kind, "params.json", &mutants, |bytes| {
            let named = |e: &dyn std::fmt::Display| format!("params.json: {e}");
            let (clip, roles) = (&f.synth.clip, &f.synth.roles);
            match kind {
                "cleanup params" => {
                    let p: CleanupParams = serde_json::from_slice(bytes).map_err(|e| named(&e))?;
                    ringside_core::cleanup::clean(clip, roles, &p).map_err(|e| named(&e))?;
                }
                "annotation params" => {
                    let p: AnnotationParams =
                        serde_json::from_slice(bytes).map_err(|e| named(&e))?;
                    p.validate().map_err(|e| named(&e))?;
                    auto_annotate(clip, roles, &ContactParams::default(), &p)
                        .map_err(|e| named(&e))?;
                }
                _ => {
                    let p: DatasetParams = serde_json::from_slice(bytes).map_err(|e| named(&e))?;
                    let take = LabelledClip {
                        name: "synth",
                        clip: &f.synth.clean,
                        roles,
                        contacts: &f.contacts,
                        labels: &f.labels,
                        fingerprint: None,
                    };
                    dataset_from_takes(&[take], &p).map_err(|e| named(&e))?;
                }
            }
            Ok(())
        });
    }
}
