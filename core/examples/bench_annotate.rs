//! Annotation benchmark: re-running auto-annotation of a 10-minute take with new thresholds
//! (what a GUI slider does), and deriving its signals once.
//!
//! Run: `cargo run --release -p ringside_core --example bench_annotate`

use std::time::Instant;

use ringside_core::annotate::{AnnotationInput, AnnotationParams, detect_all};
use ringside_core::cleanup::contacts::{ContactParams, detect_contacts};
use ringside_core::synth::{SynthParams, synthesize};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let take = synthesize(&SynthParams {
        minutes: 10.0,
        seed: 7,
        ..SynthParams::default()
    })
    .expect("synth");
    let contacts =
        detect_contacts(&take.clip, &take.roles, &ContactParams::default()).expect("contacts");
    let params = AnnotationParams::default();
    let signals: Vec<f64> = (0..5)
        .map(|_| {
            let t = Instant::now();
            std::hint::black_box(AnnotationInput::new(&take.clip, &take.roles, &params));
            t.elapsed().as_secs_f64()
        })
        .collect();
    let input = AnnotationInput::new(&take.clip, &take.roles, &params);
    let rerun: Vec<f64> = (0..11)
        .map(|i| {
            let mut p = params;
            p.punch.speed_threshold_m_s = 1.2 + 0.1 * f64::from(i) as f32;
            let t = Instant::now();
            std::hint::black_box(detect_all(&input, &contacts, &p).expect("annotate"));
            t.elapsed().as_secs_f64()
        })
        .collect();
    let (s, r) = (median(signals), median(rerun));
    println!(
        "10-minute take (36,000 frames): signals {s:.3} s once; re-annotation with new thresholds {:.1} ms; both {:.3} s (median, one thread)",
        r * 1000.0,
        s + r
    );
}
