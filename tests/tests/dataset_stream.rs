//! Datasets cut as they stream to disk: the folder is byte for byte the one the in-memory
//! path writes, whatever the number of cores; the memory needed does not grow with the
//! number of takes; an error midway leaves the folder as it was; one-pass statistics equal
//! the two-pass ones.

use ringside_core::features::dataset::{
    DatasetBuilder, DatasetFiles, DatasetParams, FILES, LabelledClip, Moments, dataset_from_takes,
    load_dataset, save_dataset,
};
use ringside_tests::{AnnotatedTake, annotated_take, temp_folder};

#[global_allocator]
static ALLOCATOR: ringside_tests::peak::PeakCounter = ringside_tests::peak::PeakCounter;

fn labelled<'a>(t: &'a AnnotatedTake, name: &'a str) -> LabelledClip<'a> {
    LabelledClip {
        name,
        clip: &t.synth.clean,
        roles: &t.synth.roles,
        contacts: &t.contacts,
        labels: &t.labels,
        fingerprint: None,
    }
}

fn mirrored() -> DatasetParams {
    DatasetParams {
        mirror: true,
        ..DatasetParams::default()
    }
}

/// Streams `takes` into `dir` with `threads` cores.
fn stream(
    dir: &std::path::Path,
    takes: &[LabelledClip<'_>],
    threads: usize,
) -> Result<ringside_core::features::dataset::DatasetHeader, String> {
    let mut builder = DatasetBuilder::for_skeleton_of(&takes[0], &mirrored(), |dims| {
        DatasetFiles::create(dir, dims)
    })
    .map_err(|e| e.to_string())?
    .threads(threads);
    for t in takes {
        builder.add(t).map_err(|e| e.to_string())?;
    }
    DatasetFiles::finish(builder).map_err(|e| e.to_string())
}

fn read(dir: &std::path::Path, name: &str) -> Vec<u8> {
    std::fs::read(dir.join(name)).unwrap_or_else(|e| panic!("{}: {e}", dir.join(name).display()))
}

#[test]
fn streamed_folders_are_the_in_memory_folder_byte_for_byte_on_any_number_of_cores() {
    let (a, b) = (annotated_take(1.0, 901), annotated_take(0.5, 902));
    let takes = [labelled(&a, "a.bvh"), labelled(&b, "b.bvh")];
    let whole = temp_folder("dataset-whole");
    let d = dataset_from_takes(&takes, &mirrored()).expect("dataset");
    save_dataset(&whole, &d).expect("saved");
    for threads in [1, 2, 3] {
        let dir = temp_folder("dataset-stream");
        let header = stream(&dir, &takes, threads).expect("streamed");
        assert_eq!(header, d.header, "{threads} cores");
        for name in FILES.iter().chain(&["header.json"]) {
            assert!(
                read(&dir, name) == read(&whole, name),
                "{name} differs with {threads} cores"
            );
        }
        let names: Vec<_> = std::fs::read_dir(&dir)
            .expect("listed")
            .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names.len(), 7, "no temporary file is left: {names:?}");
        assert_eq!(load_dataset(&dir).expect("loads"), d);
    }
}

#[test]
fn memory_does_not_grow_with_the_number_of_takes() {
    let takes: Vec<AnnotatedTake> = (0..4).map(|i| annotated_take(1.0, 910 + i)).collect();
    let names: Vec<String> = (0..4).map(|i| format!("take{i}.bvh")).collect();
    let all: Vec<LabelledClip<'_>> = takes
        .iter()
        .zip(&names)
        .map(|(t, n)| labelled(t, n))
        .collect();
    let peak = |count: usize| {
        let dir = temp_folder("dataset-memory");
        let (header, bytes) =
            ringside_tests::peak::peak_during(|| stream(&dir, &all[..count], 1).expect("streamed"));
        let on_disk: u64 = FILES
            .iter()
            .map(|n| std::fs::metadata(dir.join(n)).expect("written").len())
            .sum();
        (header.train_rows + header.validation_rows, bytes, on_disk)
    };
    let (rows_1, peak_1, disk_1) = peak(1);
    let (rows_4, peak_4, disk_4) = peak(4);
    assert!(rows_4 > 3 * rows_1, "{rows_4} rows against {rows_1}");
    assert!(disk_4 > 3 * disk_1);
    // One take's recording (and its mirror image), a round of rows and the file buffers are
    // what is held: four takes need at most 10 % more than one, and less than a third of the
    // rows they write (which the in-memory path holds whole).
    assert!(
        peak_4 as f64 <= 1.1 * peak_1 as f64,
        "peak {peak_4} bytes for 4 takes against {peak_1} for 1"
    );
    assert!(
        3 * (peak_4 as u64) < disk_4,
        "peak {peak_4} bytes against {disk_4} bytes of rows written"
    );
}

#[test]
fn an_error_midway_leaves_the_folder_as_it_was() {
    let (a, short) = (annotated_take(1.0, 921), annotated_take(1.0, 922));
    let dir = temp_folder("dataset-midway");
    let first = [labelled(&a, "a.bvh")];
    stream(&dir, &first, 2).expect("the first dataset");
    let before: Vec<Vec<u8>> = FILES
        .iter()
        .chain(&["header.json"])
        .map(|n| read(&dir, n))
        .collect();
    // The second take is cut to 20 frames: too short for w=14, refused after the first
    // take's rows have gone to the temporary files.
    let mut clip = short.synth.clean.clone();
    clip.trim(0, 20);
    let cut = LabelledClip {
        name: "short.bvh",
        clip: &clip,
        labels: &short.labels,
        ..labelled(&short, "short.bvh")
    };
    let err = stream(&dir, &[labelled(&a, "a.bvh"), cut], 2).unwrap_err();
    assert!(err.starts_with("short.bvh: too short for w=14"), "{err}");
    let after: Vec<Vec<u8>> = FILES
        .iter()
        .chain(&["header.json"])
        .map(|n| read(&dir, n))
        .collect();
    assert!(before == after, "the folder changed");
    let names: Vec<_> = std::fs::read_dir(&dir)
        .expect("listed")
        .map(|e| e.expect("entry").file_name())
        .collect();
    assert_eq!(names.len(), 7, "temporary files are removed: {names:?}");
    // A folder made for a dataset that failed is removed again.
    let fresh = dir.join("fresh");
    let err = stream(&fresh, &[labelled(&a, "a.bvh"), cut], 2).unwrap_err();
    assert!(err.starts_with("short.bvh"), "{err}");
    assert!(!fresh.exists(), "{} is left behind", fresh.display());
}

#[test]
fn one_pass_statistics_equal_two_pass_ones() {
    // Values far from zero (a mean of 1e4, a spread of 1e-2) are where a sum of squares
    // loses every digit; Welford's update keeps them.
    let width = 3;
    let mut rng = ringside_core::rng::Rng::new(7);
    let rows: Vec<f32> = (0..30_000 * width)
        .map(|i| 1e4 * (1 + i % width) as f32 + 1e-2 * (rng.unit() - 0.5))
        .collect();
    let mut m = Moments::new(width);
    for r in rows.chunks_exact(width) {
        m.push(r);
    }
    let columns = vec![
        ringside_core::features::Column {
            name: "c".into(),
            group: "g".into(),
        };
        width
    ];
    let n = m.normalization(0.0, &columns, &std::collections::BTreeMap::new());
    for c in 0..width {
        let values: Vec<f64> = rows
            .iter()
            .skip(c)
            .step_by(width)
            .map(|v| f64::from(*v))
            .collect();
        let mean = values.iter().sum::<f64>() / values.len() as f64;
        let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / values.len() as f64;
        assert_eq!(n.mean[c], mean as f32, "column {c}: the mean bit for bit");
        let std = var.sqrt() as f32;
        assert!(
            (n.std[c] - std).abs() <= 1e-6 * std,
            "column {c}: std {} against two-pass {std}",
            n.std[c]
        );
        // The f32 grid near 1e4 is 1e-3 apart, so the spread is about 2.9e-3, not 1e-2/sqrt(12).
        assert!(std > 1e-4 && std < 1e-2, "{std}");
    }
}
