//! UI frame benchmark: one egui frame of the workstation (layout and painting of the side
//! panel, viewport and the timeline with every label) on a 10-minute take, without a GPU.
//! Tessellation and the GL upload are not included.
//!
//! With a MODEL on the Xsens skeleton, its expert strip is drawn under the timeline too
//! (the trace computed first, and timed).
//!
//! Run: `cargo run --release -p ringside_app --example bench_ui [-- MODEL]`

use std::time::Instant;

use egui_kittest::Harness;
use ringside_app::gui::app::{Persisted, RingsideApp};
use ringside_core::synth::{SynthParams, synthesize, write_take};

fn main() {
    let dir = tempfile::tempdir().expect("a temporary folder");
    let path = dir.path().join("ten_minutes.bvh");
    let take = synthesize(&SynthParams {
        minutes: 10.0,
        seed: 7,
        ..SynthParams::default()
    })
    .expect("synth");
    write_take(&take, &path, false).expect("write");
    let t = Instant::now();
    let app = RingsideApp::new(Persisted::default(), Some(path), None);
    let load = t.elapsed().as_secs_f64();
    let labels = app.doc.as_ref().map_or(0, |d| d.labels.labels().len());
    let mut h = Harness::builder()
        .with_size([1600.0, 1000.0])
        .build_ui_state(|ui, app: &mut RingsideApp| app.frame(ui), app);
    h.run_steps(5);
    if let Some(model) = std::env::args().nth(1) {
        let t = Instant::now();
        {
            let app = h.state_mut();
            let doc = app.doc.as_ref().expect("the take is open");
            app.experts
                .start(model.into(), doc, || {})
                .expect("the expert run starts");
        }
        while h.state().experts.result.is_none() {
            assert!(
                h.state().experts.running(),
                "{:?}",
                h.state_mut().experts.poll()
            );
            h.state_mut().experts.poll();
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
        println!(
            "expert trace over the take: {:.2} s (rows built, gating network run)",
            t.elapsed().as_secs_f64()
        );
        h.run_steps(2);
    }
    let mut frames: Vec<f64> = (0..60)
        .map(|_| {
            let t = Instant::now();
            h.step();
            t.elapsed().as_secs_f64() * 1000.0
        })
        .collect();
    frames.sort_by(f64::total_cmp);
    println!(
        "10-minute take (36,000 frames, {labels} labels): load {load:.2} s; UI frame median {:.2} ms, p90 {:.2} ms (60 frames)",
        frames[30], frames[54]
    );
    // Re-annotation as a slider moves.
    let t = Instant::now();
    let mut p = h
        .state()
        .doc
        .as_ref()
        .map(|d| d.take.annotation)
        .unwrap_or_default();
    for i in 0..20 {
        p.punch.speed_threshold_m_s = 1.2 + 0.05 * f64::from(i) as f32;
        h.state_mut()
            .command(ringside_app::gui::document::Command::SetAnnotation(p));
    }
    println!(
        "re-annotation on a slider move: {:.1} ms each",
        t.elapsed().as_secs_f64() * 1000.0 / 20.0
    );
}
