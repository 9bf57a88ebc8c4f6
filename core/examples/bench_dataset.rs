//! Dataset benchmark: rows (w=14, fs=3, mirrored) from a 10-minute labelled take, the time
//! and the peak memory next to the size of the output matrices.
//!
//! Run: `cargo run --release -p ringside_core --example bench_dataset`

use std::time::Instant;

use ringside_core::annotate::{AnnotationParams, auto_annotate};
use ringside_core::cleanup::contacts::ContactParams;
use ringside_core::features::dataset::{
    DatasetParams, RecordedTake, build_dataset, layout_for, mirror_pairs,
};
use ringside_core::synth::{SynthParams, synthesize};

/// Peak resident memory of this process so far, bytes (Linux `VmHWM`).
fn peak_rss() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace()
        .nth(1)?
        .parse::<u64>()
        .ok()
        .map(|kb| kb * 1024)
}

fn current_rss() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmRSS:"))?;
    line.split_whitespace()
        .nth(1)?
        .parse::<u64>()
        .ok()
        .map(|kb| kb * 1024)
}

fn main() {
    let take = synthesize(&SynthParams {
        minutes: 10.0,
        seed: 7,
        ..SynthParams::default()
    })
    .expect("synth");
    let (contacts, labels) = auto_annotate(
        &take.clip,
        &take.roles,
        &ContactParams::default(),
        &AnnotationParams::default(),
    )
    .expect("labels");
    let params = DatasetParams {
        mirror: true,
        ..DatasetParams::default()
    };
    let layout = layout_for(&take.clip, &take.roles, &params).expect("layout");
    let pairs = mirror_pairs(&take.clip, &take.roles);
    let before = current_rss().unwrap_or(0);
    let t = Instant::now();
    let recorded = RecordedTake::new(
        "synth",
        &take.clip,
        &take.roles,
        &contacts,
        &labels,
        params.edges,
    )
    .expect("recorded");
    let d = build_dataset(&layout, &[(recorded, None)], Some(&pairs), &params).expect("dataset");
    let elapsed = t.elapsed().as_secs_f64();
    let peak = peak_rss().unwrap_or(0);
    let h = &d.header;
    let output = 4
        * (d.train.x.len()
            + d.train.g.len()
            + d.train.y.len()
            + d.validation.x.len()
            + d.validation.g.len()
            + d.validation.y.len());
    println!(
        "10 minutes, mirrored, w=14 fs=3: {} rows (X {}, G {}, Y {} columns) in {elapsed:.3} s; output matrices {:.1} MB; memory grew by at most {:.1} MB ({:.2}x the output)",
        h.train_rows + h.validation_rows,
        h.x_columns.len(),
        h.g_columns.len(),
        h.y_columns.len(),
        output as f64 / 1e6,
        peak.saturating_sub(before) as f64 / 1e6,
        peak.saturating_sub(before) as f64 / output as f64
    );
}
