//! A short synthesized take for tests that edit and save a take many times (15 seconds:
//! each cleanup and load is quick).

use std::path::{Path, PathBuf};

use ringside_core::synth::{SynthParams, synthesize, write_take};

/// Writes 15 seconds of synthesized sparring of `seed` as `dir/take.bvh`.
pub fn synthesized_take(dir: &Path, seed: u64) -> PathBuf {
    std::fs::create_dir_all(dir).expect("temp dir");
    let synth = synthesize(&SynthParams {
        minutes: 0.25,
        seed,
        ..SynthParams::default()
    })
    .expect("synthesizes");
    let path = dir.join("take.bvh");
    write_take(&synth, &path, false).expect("writes the take");
    path
}
