//! Synthesizer benchmark: generate a 10-minute take (36,000 frames) and render it as BVH.
//!
//! Run: `cargo run --release -p ringside_core --example bench_synth`

use std::time::Instant;

use ringside_core::io::bvh_write::xsens_bvh;
use ringside_core::synth::{SynthParams, synthesize};

fn main() {
    let params = SynthParams {
        minutes: 10.0,
        seed: 7,
        ..SynthParams::default()
    };
    let mut times = Vec::new();
    let mut bytes = 0;
    let file = tempfile::NamedTempFile::new().expect("a temporary file");
    for _ in 0..3 {
        let t = Instant::now();
        let take = synthesize(&params).expect("synth");
        let generated = t.elapsed().as_secs_f64();
        let text = xsens_bvh(&take.clip);
        std::fs::write(file.path(), &text).expect("write");
        let total = t.elapsed().as_secs_f64();
        bytes = text.len();
        times.push((generated, total));
    }
    times.sort_by(|a, b| a.1.total_cmp(&b.1));
    let (generated, total) = times[1];
    println!(
        "10-minute take (36,000 frames, {:.1} MB BVH): generated in {generated:.3} s, generated and written in {total:.3} s (median of 3)",
        bytes as f64 / 1e6
    );
}
