//! Load benchmark of `ringside serve`: a server in this process on a free loopback port,
//! 1, 4, 16 and 64 clients at once (a fresh server for each count). Lock-step: each client
//! ticks as fast as it can; the figures are the frames per second the server sustains over
//! all clients and the latency from a tick to its pose (median and 99th percentile). Real
//! time: the poses per second each client receives (60 is full rate) and how long the
//! server's ticks took (every real-time client driven one frame in one batch and its pose
//! handed to the socket; median and 99th percentile).
//!
//! Run: `cargo run --release -p ringside_app --example bench_serve -- MODEL [TAKE] [SECONDS]
//! [bf16]` (TAKE: a labelled take on the model's skeleton, default the shipped sample with
//! its take file; SECONDS per run, default 3; `bf16`: the controllers hold bf16 expert
//! weights, as `ringside serve --bf16`).

use std::net::{TcpListener, TcpStream};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

use ringside_app::cli::serve::{Served, serve};
use tungstenite::stream::MaybeTlsStream;
use tungstenite::{Message, WebSocket};

type Client = WebSocket<MaybeTlsStream<TcpStream>>;

fn text(ws: &mut Client) -> String {
    loop {
        match ws.read().expect("the server answers") {
            Message::Text(t) => return t.as_str().to_owned(),
            Message::Close(_) => panic!("the server closed"),
            _ => {}
        }
    }
}

fn connect(url: &str) -> Client {
    let (mut ws, _) = tungstenite::connect(url).expect("connects");
    let _hello = text(&mut ws);
    ws
}

/// One lock-step client for `seconds`: the latencies of its ticks, seconds.
fn lockstep_client(url: &str, seconds: f64) -> Vec<f64> {
    let mut ws = connect(url);
    ws.send(Message::text(r#"{"cmd":"mode","lockstep":true}"#))
        .expect("sends");
    // Real-time poses may come before the reply: the client starts in real time.
    while !text(&mut ws).starts_with(r#"{"type":"mode""#) {}
    ws.send(Message::text(r#"{"cmd":"step","velocity":[0,0.5]}"#))
        .expect("sends");
    let end = Instant::now() + Duration::from_secs_f64(seconds);
    let mut latencies = Vec::new();
    while Instant::now() < end {
        let t = Instant::now();
        ws.send(Message::text(r#"{"cmd":"tick"}"#)).expect("sends");
        let pose = text(&mut ws);
        latencies.push(t.elapsed().as_secs_f64());
        assert!(pose.starts_with(r#"{"type":"pose""#), "{pose}");
    }
    let _ = ws.close(None);
    latencies
}

/// One real-time client for `seconds`: poses received per second.
fn realtime_client(url: &str, seconds: f64) -> f64 {
    let mut ws = connect(url);
    let start = Instant::now();
    let end = start + Duration::from_secs_f64(seconds);
    let mut poses = 0;
    while Instant::now() < end {
        let _ = text(&mut ws);
        poses += 1;
    }
    let _ = ws.close(None);
    f64::from(poses) / start.elapsed().as_secs_f64()
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let model = PathBuf::from(args.next().ok_or_else(|| {
        anyhow::anyhow!(
            "usage: bench_serve MODEL [TAKE] [SECONDS] [bf16] (train one with `ringside train`)"
        )
    })?);
    let take = args
        .next()
        .map_or_else(ringside_app::default_take, PathBuf::from);
    let seconds: f64 = args.next().map_or(Ok(3.0), |s| s.parse())?;
    let mut served = Served::load(&model, &take, None)?;
    if args.next().as_deref() == Some("bf16") {
        served.precision = ringside_trainer::predictor::Precision::Bf16;
    }
    let served = Arc::new(served);
    println!(
        "{} ({} cores)",
        ringside_trainer::gemm::machine(),
        std::thread::available_parallelism().map_or(1, std::num::NonZero::get)
    );
    println!(
        "clients | lock-step frames/s (all) | tick latency median / p99 | real time poses/s per client (min / mean) | server tick median / p99"
    );
    for clients in [1, 4, 16, 64] {
        let listener = TcpListener::bind("127.0.0.1:0")?;
        let url = format!("ws://{}", listener.local_addr()?);
        let stop = Arc::new(AtomicBool::new(false));
        let server = {
            let (stop, served) = (stop.clone(), served.clone());
            std::thread::Builder::new()
                .name("bench-serve".to_owned())
                .spawn(move || serve(&listener, &served, &stop, 128))?
        };
        let lock: Vec<Vec<f64>> = std::thread::scope(|s| {
            let handles: Vec<_> = (0..clients)
                .map(|_| s.spawn(|| lockstep_client(&url, seconds)))
                .collect();
            handles
                .into_iter()
                .map(|h| h.join().expect("client"))
                .collect()
        });
        let mut all: Vec<f64> = lock.iter().flatten().copied().collect();
        all.sort_by(f64::total_cmp);
        let fps = all.len() as f64 / seconds;
        let rates: Vec<f64> = std::thread::scope(|s| {
            let handles: Vec<_> = (0..clients)
                .map(|_| s.spawn(|| realtime_client(&url, seconds)))
                .collect();
            handles
                .into_iter()
                .map(|h| h.join().expect("client"))
                .collect()
        });
        stop.store(true, std::sync::atomic::Ordering::SeqCst);
        let summary = server.join().expect("server thread")?;
        let mut ticks: Vec<f64> = summary.tick_s.iter().map(|t| f64::from(*t)).collect();
        ticks.sort_by(f64::total_cmp);
        let min = rates.iter().copied().fold(f64::INFINITY, f64::min);
        let mean = rates.iter().sum::<f64>() / rates.len() as f64;
        println!(
            "{clients:>7} | {fps:>24.0} | {:>9.2} / {:>6.2} ms | {min:>5.1} / {mean:>5.1} | {:>6.2} / {:>6.2} ms ({} ticks)",
            percentile(&all, 0.5) * 1000.0,
            percentile(&all, 0.99) * 1000.0,
            percentile(&ticks, 0.5) * 1000.0,
            percentile(&ticks, 0.99) * 1000.0,
            ticks.len()
        );
        println!(
            "        served {} clients, {} frames",
            summary.clients, summary.frames
        );
    }
    Ok(())
}
