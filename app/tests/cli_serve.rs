//! `ringside serve` end to end: a model trained on the sample take is served on a free
//! loopback port; a lock-step client punches at the first dataset target of `ringside
//! evaluate` and its wrist's closest approach matches the evaluation's to 0.1 mm; a second
//! client's garbage (malformed JSON, an unknown command, an infinite velocity, a tick
//! outside lock-step) gets error replies while it stays connected, then it vanishes
//! without closing and the first keeps being served; a lock-step step in world coordinates
//! walks `evaluate`'s forward stepping path to 0.1 mm; a real-time client gets 60 Hz poses;
//! the Python example (when the `websockets` package is there; CI installs it) prints its
//! closest approach; Ctrl-C stops the server cleanly.

use std::io::{BufRead, BufReader};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

#[path = "common/interrupt.rs"]
mod signal;

use signal::interrupt;
use tungstenite::stream::MaybeTlsStream;
use tungstenite::{Message, WebSocket};

type Client = WebSocket<MaybeTlsStream<TcpStream>>;

fn ringside(args: &[&str], paths: &[&Path]) -> std::process::Output {
    let out = Command::new(env!("CARGO_BIN_EXE_ringside"))
        .args(args)
        .args(paths)
        .output()
        .expect("runs");
    assert!(
        out.status.success(),
        "ringside {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn receive(ws: &mut Client) -> serde_json::Value {
    loop {
        match ws.read().expect("the server answers") {
            Message::Text(t) => return serde_json::from_str(t.as_str()).expect("JSON"),
            Message::Close(c) => panic!("closed: {c:?}"),
            _ => {}
        }
    }
}

fn send(ws: &mut Client, json: &str) {
    ws.send(Message::text(json.to_owned())).expect("sends");
}

fn connect(url: &str) -> (Client, serde_json::Value) {
    let (mut ws, _) = tungstenite::connect(url).expect("connects");
    let hello = receive(&mut ws);
    assert_eq!(hello["type"], "hello", "{hello}");
    (ws, hello)
}

fn point(v: &serde_json::Value) -> glam::Vec3 {
    let f = |i: usize| v[i].as_f64().expect("a number") as f32;
    glam::Vec3::new(f(0), f(1), f(2))
}

/// Punches `hand` at `target` (character frame) in lock-step; returns the closest approach
/// of the wrist, metres, and the frames the punch ran.
fn punch(ws: &mut Client, hello: &serde_json::Value, hand: &str, target: [f32; 3]) -> (f32, u64) {
    let h = usize::from(hand == "right");
    let wrist = hello["wrists"][h].as_u64().expect("wrist index") as usize;
    send(
        ws,
        &format!(r#"{{"cmd": "punch", "hand": "{hand}", "target": {target:?}}}"#),
    );
    let mut world = None;
    let mut closest = f32::INFINITY;
    for frames in 1..=120 {
        send(ws, r#"{"cmd": "tick"}"#);
        let pose = receive(ws);
        assert_eq!(pose["type"], "pose", "{pose}");
        let w = *world.get_or_insert_with(|| point(&pose["punches"][h]));
        closest = closest.min((point(&pose["joints"][wrist]) - w).length());
        if pose["punches"][h].is_null() {
            return (closest, frames);
        }
    }
    panic!("the punch never ended");
}

/// A copy of the sample take, annotated, and a quick one-epoch model trained on it
/// (`train_flags` added to `ringside train`).
fn sample_model(what: &str, train_flags: &[&str]) -> (PathBuf, PathBuf) {
    let take = ringside_tests::sample_copy(what);
    let dir = take.parent().expect("the copy's folder");
    let (model, data) = (dir.join("model.safetensors"), dir.join("ds"));
    ringside(&["annotate"], &[&take]);
    ringside(&["dataset", "--out"], &[&data, &take]);
    let mut args = vec!["train", "--preset", "quick", "--epochs", "1"];
    args.extend_from_slice(train_flags);
    args.push("--out");
    ringside(&args, &[&model, &data]);
    (take, model)
}

#[test]
fn the_controller_is_served_over_websocket() {
    let (take, model) = sample_model("serve", &[]);
    let dir = take.parent().expect("the copy's folder").to_path_buf();
    let out = ringside(
        &[
            "evaluate",
            "--json",
            "--start",
            "300",
            "--max-punches",
            "1",
            "--grid",
            "1",
        ],
        &[&model, &take],
    );
    let eval: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let first = &eval["dataset_punches"][0];
    let hand = if first["hand"].as_u64() == Some(0) {
        "left"
    } else {
        "right"
    };
    let target = point(&first["target_local"]).to_array();
    let evaluated = first["closest_m"].as_f64().unwrap() as f32;

    let mut server = Command::new(env!("CARGO_BIN_EXE_ringside"))
        .args(["serve", "--port", "0", "--start", "300", "--take"])
        .arg(&take)
        .arg(&model)
        .stdout(Stdio::piped())
        .spawn()
        .expect("the server starts");
    let mut lines = BufReader::new(server.stdout.take().unwrap()).lines();
    let banner = lines.next().expect("a banner").expect("text");
    println!("{banner}");
    let url: String = banner
        .split_whitespace()
        .find(|w| w.starts_with("ws://"))
        .expect("the address")
        .to_owned();

    // Client A, lock-step: the same punch as the evaluation's first, the same approach.
    let (mut a, hello) = connect(&url);
    assert_eq!(hello["joints"].as_array().unwrap().len(), 23);
    assert_eq!(hello["start_frame"], 300);
    send(&mut a, r#"{"cmd": "mode", "lockstep": true}"#);
    assert_eq!(receive(&mut a)["mode"], "lockstep");
    let (closest, frames) = punch(&mut a, &hello, hand, target);
    println!(
        "served {hand} punch: closest {:.2} cm over {frames} frames; evaluate: {:.2} cm",
        closest * 100.0,
        evaluated * 100.0
    );
    assert!(
        (closest - evaluated).abs() < 1e-4,
        "served {closest} m, evaluated {evaluated} m"
    );

    // Client B: every bad message gets an error and the session goes on. A tick outside
    // lock-step first, then lock-step, so that no real-time pose comes between the replies.
    let (mut b, _) = connect(&url);
    send(&mut b, r#"{"cmd": "tick"}"#);
    let reply = receive(&mut b);
    assert_eq!(reply["type"], "error", "a tick in real time: {reply}");
    send(&mut b, r#"{"cmd": "mode", "lockstep": true}"#);
    assert_eq!(receive(&mut b)["mode"], "lockstep");
    for bad in [
        "{oops",
        r#"{"cmd": "jump"}"#,
        r#"{"cmd": "step", "velocity": [1e39, 0]}"#,
        r#"{"cmd": "tick", "frames": 0}"#,
        r#"{"cmd": "punch", "hand": "left", "target": [0, 1, 40]}"#,
        r#"{"cmd": "reset", "frame": 1000000000000}"#,
        r#"{"cmd": "settings", "settings": {"tau": -1}}"#,
        r#"{"cmd": "settings", "settings": {"foot_lock": {"grip": 1}}}"#,
    ] {
        send(&mut b, bad);
        let reply = receive(&mut b);
        println!("{bad} -> {}", reply["message"]);
        assert_eq!(reply["type"], "error", "{bad}: {reply}");
    }
    // A settings message changes the fields it names and keeps the others.
    send(
        &mut b,
        r#"{"cmd": "settings", "settings": {"tau": 0.3, "input_clamp_std": 8, "foot_lock": {"enabled": false}}}"#,
    );
    let reply = receive(&mut b);
    assert_eq!(reply["type"], "settings", "{reply}");
    let s = &reply["settings"];
    assert!((s["tau"].as_f64().unwrap() - 0.3).abs() < 1e-6, "{s}");
    assert_eq!(s["input_clamp_std"], 8.0);
    assert_eq!(s["foot_lock"]["enabled"], false);
    assert_eq!(s["foot_lock"]["release_frames"], 8);
    assert_eq!(s["speed_feedback"], 1.0);
    send(&mut b, r#"{"cmd": "tick", "frames": 3}"#);
    for f in 1..=3 {
        let pose = receive(&mut b);
        assert_eq!(pose["frame"], f);
        assert_eq!(pose["rotations"].as_array().unwrap().len(), 23);
    }
    // B vanishes without a close; A is still served, from where it was.
    drop(b);
    send(&mut a, r#"{"cmd": "tick"}"#);
    let pose = receive(&mut a);
    assert_eq!(pose["frame"].as_u64(), Some(frames + 1));

    // Client D, lock-step: a step in world coordinates at the evaluation's forward stepping
    // velocity walks the evaluation's path, frame for frame (its direction fixed as
    // evaluate's is; a step in the character's frame turns with the boxer).
    let forward = eval["steps"]
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["direction"].as_f64() == Some(1.0))
        .expect("a forward stepping trial");
    let [vx, vz] = [0, 1].map(|i| forward["velocity_m_s"][i].as_f64().unwrap());
    let path = forward["path_m"].as_array().unwrap();
    let (mut d, _) = connect(&url);
    send(&mut d, r#"{"cmd": "mode", "lockstep": true}"#);
    assert_eq!(receive(&mut d)["mode"], "lockstep");
    send(
        &mut d,
        &format!(r#"{{"cmd": "step", "velocity": [{vx}, {vz}], "space": "world"}}"#),
    );
    send(
        &mut d,
        &format!(r#"{{"cmd": "tick", "frames": {}}}"#, path.len()),
    );
    let mut worst = 0.0_f64;
    for p in path {
        let pose = receive(&mut d);
        let root = &pose["root"]["position"];
        let (x, z) = (root[0].as_f64().unwrap(), root[2].as_f64().unwrap());
        let (ex, ez) = (p[0].as_f64().unwrap(), p[1].as_f64().unwrap());
        worst = worst.max((x - ex).hypot(z - ez));
    }
    println!(
        "world step: {} frames, farthest from the evaluation's path {:.4} mm",
        path.len(),
        worst * 1000.0
    );
    assert!(worst < 1e-4, "{worst} m");
    drop(d);

    // Client C, real time: poses arrive at about 60 Hz.
    let (mut c, _) = connect(&url);
    let started = Instant::now();
    let mut last = 0;
    for _ in 0..60 {
        let pose = receive(&mut c);
        let f = pose["frame"].as_u64().unwrap();
        assert!(f > last);
        last = f;
    }
    let hz = 60.0 / started.elapsed().as_secs_f64();
    println!("real time: 60 poses at {hz:.1} Hz");
    assert!((40.0..80.0).contains(&hz), "{hz} Hz");
    drop(c);

    // The Python example, where its WebSocket package is installed.
    let example = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/serve_client.py");
    let has_websockets = Command::new("python3")
        .args(["-c", "import websockets.sync.client"])
        .status()
        .is_ok_and(|s| s.success());
    if has_websockets {
        let out = Command::new("python3")
            .arg(&example)
            .arg(&url)
            .output()
            .expect("python runs");
        let text = String::from_utf8_lossy(&out.stdout);
        println!("python: {text}");
        assert!(
            out.status.success() && text.contains("closest approach of the left wrist"),
            "{text}{}",
            String::from_utf8_lossy(&out.stderr)
        );
    } else {
        println!("skipped the Python example: `pip install websockets` to run it");
    }

    // Ctrl-C stops it cleanly.
    drop(a);
    assert!(interrupt(server.id()), "SIGINT sent");
    let deadline = Instant::now() + Duration::from_secs(10);
    let status = loop {
        if let Some(s) = server.try_wait().unwrap() {
            break s;
        }
        assert!(Instant::now() < deadline, "the server did not stop");
        std::thread::sleep(Duration::from_millis(20));
    };
    assert!(status.success(), "{status}");
    let rest: Vec<String> = lines.map_while(Result::ok).collect();
    println!("{rest:?}");
    assert!(rest.iter().any(|l| l.starts_with("stopped:")), "{rest:?}");
    let _: PathBuf = dir.clone();
    std::fs::remove_dir_all(&dir).ok();
}

/// The stage drives every due session in one batched pass; each session's poses are bit for
/// bit the ones it gets driven alone on its own predictor, whatever the others do (here five
/// sessions: standing, stepping three ways, punching, one with its inputs clamped).
#[test]
fn sessions_driven_in_one_batch_get_the_poses_they_get_alone() {
    use ringside_app::cli::serve::{BatchRows, Served, Session, step_sessions};
    use ringside_trainer::batch_predictor::BatchPredictor;
    let (take, model) = sample_model("serve-batch", &["--no-check"]);
    let served = Served::load(&model, &take, Some(300)).expect("served");
    let commands: [&[&str]; 5] = [
        &[],
        &[r#"{"cmd": "step", "velocity": [0, 0.8]}"#],
        &[r#"{"cmd": "step", "velocity": [-0.5, -0.3]}"#],
        &[r#"{"cmd": "punch", "hand": "left", "target": [0.2, 1.5, 0.6]}"#],
        &[
            r#"{"cmd": "settings", "settings": {"input_clamp_std": 1.5}}"#,
            r#"{"cmd": "step", "velocity": [0.4, 0]}"#,
        ],
    ];
    let start = |i: usize| {
        let (mut s, _) = Session::new(&served, served.start).expect("a session");
        for c in commands[i] {
            let (replies, frames) = s.handle(c);
            assert_eq!(frames, 0);
            assert!(
                replies
                    .iter()
                    .all(|r| !matches!(r, ringside_app::cli::serve::ServerMessage::Error { .. })),
                "{c}"
            );
        }
        s
    };
    let mut alone: Vec<Session<'_>> = (0..5).map(start).collect();
    let mut together: Vec<Session<'_>> = (0..5).map(start).collect();
    let mut batch = BatchPredictor::new(&served.model, 2, served.precision);
    let mut rows = BatchRows::default();
    let json = |m: &ringside_app::cli::serve::ServerMessage| serde_json::to_string(m).unwrap();
    let mut moved = [0.0_f32; 5];
    for frame in 0..90 {
        // Session 3 punches again halfway: inputs differ frame by frame across the batch.
        if frame == 45 {
            for s in [&mut alone[3], &mut together[3]] {
                s.handle(r#"{"cmd": "punch", "hand": "right", "target": [-0.1, 1.3, 0.5]}"#);
            }
        }
        let expected: Vec<String> = alone.iter_mut().map(|s| json(&s.step())).collect();
        let mut all: Vec<&mut Session<'_>> = together.iter_mut().collect();
        let got: Vec<String> = step_sessions(&mut all, &mut batch, &mut rows)
            .iter()
            .map(json)
            .collect();
        assert_eq!(got, expected, "frame {frame}");
        for (m, pose) in moved.iter_mut().zip(&got) {
            let v: serde_json::Value = serde_json::from_str(pose).unwrap();
            *m = m.max(point(&v["root"]["position"]).length());
        }
    }
    // The sessions did different things (so the batch mixed different rows).
    assert!(moved[1] > 0.2 && moved[2] > 0.1, "{moved:?}");
}
