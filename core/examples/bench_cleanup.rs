//! Cleanup benchmark: contact detection plus cleanup of a 10-minute 60 Hz take.
//!
//! Run: `cargo run --release -p ringside_core --example bench_cleanup`

use std::time::Instant;

use ringside_core::cleanup::contacts::{ContactParams, detect_contacts};
use ringside_core::cleanup::{CleanupParams, clean};
use ringside_core::synth::{SynthParams, synthesize};

fn main() {
    let take = synthesize(&SynthParams {
        minutes: 10.0,
        seed: 7,
        ..SynthParams::default()
    })
    .expect("synth");
    let mut detect = Vec::new();
    let mut full = Vec::new();
    let mut rounds = 0;
    for _ in 0..3 {
        let t = Instant::now();
        std::hint::black_box(
            detect_contacts(&take.clip, &take.roles, &ContactParams::default()).expect("contacts"),
        );
        detect.push(t.elapsed().as_secs_f64());
        let t = Instant::now();
        let result = clean(&take.clip, &take.roles, &CleanupParams::default()).expect("clean");
        rounds = std::hint::black_box(result).rounds;
        full.push(t.elapsed().as_secs_f64());
    }
    detect.sort_by(f64::total_cmp);
    full.sort_by(f64::total_cmp);
    println!(
        "10-minute take (36,000 frames): contacts {:.3} s; contacts + cleanup {:.3} s in {rounds} rounds (median of 3, one thread)",
        detect[1], full[1]
    );
}
