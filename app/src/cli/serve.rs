//! `ringside serve`: the trained controller as a local WebSocket server for game engines
//! and scripts. Each client gets its own controller, started from a frame of a labelled
//! take, and talks JSON, one message per frame: it sends commands (step velocity and punch
//! targets in the character's frame, reset, lock-step mode and ticks) and receives poses
//! (root, joint positions and local rotations, foot contacts, gating weights) at 60 Hz, or
//! one per tick in lock-step mode. A bad message gets an error reply and the client stays;
//! a client that vanishes ends only its own session. The protocol is in docs/commands.md.
//!
//! Data flow: the listener accepts on loopback (another address only with `--listen`) and
//! hands each client, after its handshake, to the stage: one thread holding every
//! [`Session`], which drives all the frames due at once (every real-time client on the
//! 60 Hz clock, every lock-step client with a tick asked) as one batched pass of the network
//! ([`step_sessions`]), each pose bit for bit the one the session would get alone; [`serve`]
//! is the loop the command and the load benchmark (`app/examples/bench_serve.rs`) share.

use std::io::ErrorKind;
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use anyhow::Context as _;
use clap::Args;
use glam::{Quat, Vec3};
use serde::{Deserialize, Serialize};
use tungstenite::{Message, WebSocket};

use ringside_core::Skeleton;
use ringside_core::features::dataset::{EdgeMode, RecordedTake};
use ringside_core::kinematics::from_positions::locals_from_positions;
use ringside_trainer::batch_predictor::BatchPredictor;
use ringside_trainer::controller::{ControlInput, ControlSettings, Controller, ControllerState};
use ringside_trainer::model::Model;
use ringside_trainer::predictor::Precision;
use ringside_trainer::recovery::RecoveryPoses;

/// The protocol's version, sent in the hello message.
pub const PROTOCOL_VERSION: u32 = 1;
/// Fastest step asked, m/s (about twice a boxer's lunge).
const MAX_SPEED_M_S: f32 = 5.0;
/// Farthest punch target from the root, metres.
const MAX_REACH_M: f32 = 3.0;
/// Most frames one tick may ask for (10 s).
const MAX_TICK_FRAMES: u32 = 600;

/// Arguments of `ringside serve`.
#[derive(Debug, Args)]
pub struct ServeArgs {
    /// The model file (`ringside train` writes it).
    pub model: PathBuf,
    /// A labelled take on the model's skeleton: every client's controller starts from it
    /// (default: the shipped sample take).
    #[arg(long)]
    pub take: Option<PathBuf>,
    /// The frame of the take every client starts from (default: the first the features
    /// allow).
    #[arg(long)]
    pub start: Option<usize>,
    /// Port on loopback (0: any free one, printed).
    #[arg(long, default_value_t = 7878)]
    pub port: u16,
    /// Listen on this address instead of loopback (e.g. `0.0.0.0:7878`): reachable from
    /// other machines, with no authentication.
    #[arg(long, value_name = "ADDR")]
    pub listen: Option<SocketAddr>,
    /// Most clients served at once; more are told so and closed.
    #[arg(long, default_value_t = 64)]
    pub max_clients: usize,
    /// Run the network with bf16 expert weights: about half the time per frame, at a small
    /// error against f32 (see docs/benchmarks.md)
    #[arg(long)]
    pub bf16: bool,
    /// Controller settings every session starts with (a client changes its own with the
    /// `settings` message).
    #[command(flatten)]
    pub control: super::control_args::ControlArgs,
}

/// What every client's controller is made from.
pub struct Served {
    /// The model.
    pub model: Model,
    /// The take the controllers start from.
    pub take: RecordedTake,
    /// Its skeleton (joint names, parents, offsets).
    pub skeleton: Skeleton,
    /// The frame every client starts from.
    pub start: usize,
    /// Seconds per frame.
    pub frame_time_s: f64,
    /// The model file's name, for the hello message.
    pub model_name: String,
    /// How the controllers hold the expert weights (f32 unless asked).
    pub precision: Precision,
    /// Recorded states of the take every controller restarts from when a prediction is
    /// refused (shared by all sessions).
    pub recovery: Option<Arc<RecoveryPoses>>,
    /// The controller settings every session starts with.
    pub control: ControlSettings,
}

impl Served {
    /// Loads `model` and the labelled `take` it starts from.
    pub fn load(
        model: &std::path::Path,
        take: &std::path::Path,
        start: Option<usize>,
    ) -> anyhow::Result<Self> {
        let m = Model::load(model).with_context(|| format!("{}", model.display()))?;
        let labelled = super::open_labelled(take)?;
        m.fits_skeleton(&labelled.clip.skeleton)
            .map_err(|e| anyhow::anyhow!("{}: {e}", model.display()))?;
        let name = take
            .file_name()
            .map_or_else(|| "take".to_owned(), |n| n.to_string_lossy().into_owned());
        let recorded = labelled
            .as_labelled(&name)
            .recorded(EdgeMode::Skip)
            .with_context(|| format!("{}", take.display()))?;
        let layout = &m.header.dataset.layout;
        let (_, start) = ControllerState::start_at(&recorded, layout, start.unwrap_or(0))
            .with_context(|| format!("{}", take.display()))?;
        Ok(Self {
            skeleton: labelled.clip.skeleton.clone(),
            frame_time_s: labelled.clip.frame_time_s,
            model_name: model
                .file_name()
                .map_or_else(String::new, |n| n.to_string_lossy().into_owned()),
            recovery: RecoveryPoses::from_take(&recorded, layout).map(Arc::new),
            take: recorded,
            start,
            precision: Precision::F32,
            control: ControlSettings::of_model(&m)
                .with_context(|| format!("{}", model.display()))?,
            model: m,
        })
    }
}

/// Left or right hand.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Hand {
    /// Left.
    Left,
    /// Right.
    Right,
}

/// Where a punch target or a step velocity is given.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Space {
    /// The character's frame now: x left, y up, z forward, metres from the root on the
    /// floor.
    #[default]
    Character,
    /// World coordinates, metres (y up).
    World,
}

/// A client's command.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(tag = "cmd", rename_all = "snake_case", deny_unknown_fields)]
pub enum ClientCommand {
    /// Step at this velocity `[x, z]`, m/s (`[0, 0]` stands): in the character's frame, turning
    /// with it (the default), or in world coordinates, a fixed direction.
    Step {
        /// Sideways (+x: the character's left) and forward (+z) speed, or world x and z.
        velocity: [f32; 2],
        /// The velocity's space (default: the character's frame).
        #[serde(default)]
        space: Space,
    },
    /// Punch with `hand` at `target`.
    Punch {
        /// Which hand.
        hand: Hand,
        /// The target, metres.
        target: [f32; 3],
        /// The target's space (default: the character's frame).
        #[serde(default)]
        space: Space,
    },
    /// Turn to face the direction `[x, z]` and hold it: in the character's frame (`[1, 0]`
    /// a quarter turn to its left; the default) or in world coordinates. The character
    /// turns at up to 1.5 rad/s (`MAX_TURN_RAD_S`) and keeps facing there until asked again.
    Face {
        /// The direction (any length but zero).
        direction: [f32; 2],
        /// The direction's space (default: the character's frame).
        #[serde(default)]
        space: Space,
    },
    /// Start again from a frame of the take (default: the start frame).
    Reset {
        /// The frame.
        #[serde(default)]
        frame: Option<usize>,
    },
    /// Lock-step (a pose per tick) or real time (60 Hz).
    Mode {
        /// True for lock-step.
        lockstep: bool,
    },
    /// Lock-step only: advance this many frames (default 1), a pose for each.
    Tick {
        /// Frames.
        #[serde(default)]
        frames: Option<u32>,
    },
    /// Change this session's controller settings: any subset of their fields, the rest
    /// kept (without `settings`: only the reply with the current ones).
    Settings {
        /// Fields of `ControlSettings`, as JSON.
        #[serde(default)]
        settings: Option<serde_json::Value>,
    },
}

/// The character's root in a pose message.
#[derive(Clone, Debug, Serialize)]
pub struct Root {
    /// On the floor under the hips, world metres.
    pub position: [f32; 3],
    /// Facing about +y, radians (0 faces +z).
    pub yaw: f32,
}

/// What the server sends.
#[derive(Clone, Debug, Serialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum ServerMessage {
    /// Once on connecting: the skeleton and the session.
    Hello {
        /// [`PROTOCOL_VERSION`].
        protocol: u32,
        /// The model file.
        model: String,
        /// Joint names, in the order of every pose's arrays.
        joints: Vec<String>,
        /// Each joint's parent index (`null` for the root).
        parents: Vec<Option<usize>>,
        /// The left and right wrist (indices into `joints`).
        wrists: [usize; 2],
        /// Heel and toe, left then right (indices into `joints`; the order of `contacts`).
        feet: [usize; 4],
        /// Seconds per frame.
        frame_time_s: f64,
        /// Experts of the gating network (length of `gating`).
        experts: usize,
        /// The take frame the controller started from.
        start_frame: usize,
        /// "realtime" or "lockstep".
        mode: &'static str,
    },
    /// One frame of the controller.
    Pose {
        /// Frames driven since the start or the last reset.
        frame: u64,
        /// The root.
        root: Root,
        /// World joint positions, metres.
        joints: Vec<[f32; 3]>,
        /// Local joint rotations on the skeleton (x, y, z, w) reproducing `joints`.
        rotations: Vec<[f32; 4]>,
        /// Heel and toe contacts, left then right.
        contacts: [bool; 4],
        /// The experts' blend weights.
        gating: Vec<f32>,
        /// Each hand's punch target while it punches (world), else `null`.
        punches: [Option<[f32; 3]>; 2],
        /// Predictions the controller refused so far (diverged; see docs/commands.md).
        refused: u64,
        /// Frames spent recovering from refused predictions so far (the controller restarts
        /// from the nearest recorded pose; a frame counts until predictions are accepted).
        recovery_frames: u64,
    },
    /// The mode changed.
    Mode {
        /// "realtime" or "lockstep".
        mode: &'static str,
    },
    /// The controller started again.
    Reset {
        /// The take frame it started from.
        frame: usize,
    },
    /// The session's controller settings (after a `settings` message).
    Settings {
        /// Every field.
        settings: ControlSettings,
    },
    /// A message could not be used; the session goes on.
    Error {
        /// What was wrong.
        message: String,
    },
}

fn mode_name(lockstep: bool) -> &'static str {
    if lockstep { "lockstep" } else { "realtime" }
}

/// One client's controller and what it was asked.
pub struct Session<'m> {
    served: &'m Served,
    controller: Controller<'m>,
    /// Step velocity (x, z), m/s, in `velocity_space`.
    velocity: [f32; 2],
    /// The step velocity's space.
    velocity_space: Space,
    /// A punch asked and not yet passed on (hand, world target).
    punch: Option<(usize, Vec3)>,
    /// A facing asked and not yet passed on (world direction).
    facing: Option<Vec3>,
    lockstep: bool,
    frame: u64,
    /// This frame's local rotations, and last frame's (empty before the first) for the
    /// solver's continuity.
    rotations: Vec<Quat>,
    previous: Vec<Quat>,
    /// The weights' precision of the session's own predictor ([`Session::step`]).
    own_precision: Precision,
}

impl<'m> Session<'m> {
    /// A controller at take frame `frame` (clamped to the frames the features allow),
    /// driven alone by [`Session::step`] or with others by [`step_sessions`].
    pub fn new(served: &'m Served, frame: usize) -> anyhow::Result<(Self, usize)> {
        Self::with_own(served, frame, served.precision)
    }

    /// A session the server drives only through [`step_sessions`]: its own predictor keeps
    /// the model's f32 weights unconverted (a bf16 copy per client would cost 8.7 MB and a
    /// few milliseconds of the stage at every join at the thesis' sizes).
    fn batched(served: &'m Served, frame: usize) -> anyhow::Result<(Self, usize)> {
        Self::with_own(served, frame, Precision::F32)
    }

    fn with_own(
        served: &'m Served,
        frame: usize,
        own_precision: Precision,
    ) -> anyhow::Result<(Self, usize)> {
        let layout = &served.model.header.dataset.layout;
        let (state, used) = ControllerState::start_at(&served.take, layout, frame)?;
        let mut controller = Controller::with_precision(
            &served.model,
            state,
            &served.skeleton.parents(),
            1,
            own_precision,
        )?
        .with_recovery(served.recovery.clone());
        controller.settings = served.control;
        Ok((
            Self {
                served,
                controller,
                velocity: [0.0; 2],
                velocity_space: Space::Character,
                punch: None,
                facing: None,
                lockstep: false,
                frame: 0,
                rotations: Vec::new(),
                previous: Vec::new(),
                own_precision,
            },
            used,
        ))
    }

    /// The hello message.
    #[must_use]
    pub fn hello(&self) -> ServerMessage {
        let s = self.served;
        ServerMessage::Hello {
            protocol: PROTOCOL_VERSION,
            model: s.model_name.clone(),
            joints: s.skeleton.joints.iter().map(|j| j.name.clone()).collect(),
            parents: s.skeleton.parents(),
            wrists: s.model.header.dataset.layout.effectors.hands,
            feet: s.model.header.dataset.layout.effectors.feet,
            frame_time_s: s.frame_time_s,
            experts: s.model.network.dims.experts,
            start_frame: s.start,
            mode: mode_name(self.lockstep),
        }
    }

    /// True in lock-step mode.
    #[must_use]
    pub fn lockstep(&self) -> bool {
        self.lockstep
    }

    /// Handles one text message; returns the replies, and the frames to step now (ticks).
    pub fn handle(&mut self, text: &str) -> (Vec<ServerMessage>, u32) {
        let error = |message: String| (vec![ServerMessage::Error { message }], 0);
        let command: ClientCommand = match serde_json::from_str(text) {
            Ok(c) => c,
            Err(e) => return error(format!("not a command: {e}")),
        };
        match command {
            ClientCommand::Step { velocity, space } => {
                let speed = velocity[0].hypot(velocity[1]);
                if !(speed.is_finite() && speed <= MAX_SPEED_M_S) {
                    return error(format!(
                        "step velocity {velocity:?}: expected finite m/s up to {MAX_SPEED_M_S} in magnitude"
                    ));
                }
                (self.velocity, self.velocity_space) = (velocity, space);
                (Vec::new(), 0)
            }
            ClientCommand::Face { direction, space } => {
                let [x, z] = direction;
                let d = Vec3::new(x, 0.0, z);
                if !(d.is_finite() && d.length() > 1e-6) {
                    return error(format!(
                        "face direction {direction:?}: expected a finite, non-zero [x, z]"
                    ));
                }
                self.facing = Some(match space {
                    Space::Character => self.controller.state.current.rotation() * d,
                    Space::World => d,
                });
                (Vec::new(), 0)
            }
            ClientCommand::Punch {
                hand,
                target,
                space,
            } => {
                let t = Vec3::from_array(target);
                let local = self.controller.state.current;
                let world = match space {
                    Space::Character => local.point_to_world(t),
                    Space::World => t,
                };
                let reach = local.point_to_local(world);
                let reach = Vec3::new(reach.x, 0.0, reach.z).length();
                if !(world.is_finite() && reach <= MAX_REACH_M) {
                    return error(format!(
                        "punch target {target:?}: expected finite metres within {MAX_REACH_M} m of the character"
                    ));
                }
                self.punch = Some((
                    match hand {
                        Hand::Left => 0,
                        Hand::Right => 1,
                    },
                    world,
                ));
                (Vec::new(), 0)
            }
            ClientCommand::Reset { frame } => {
                let rows = self
                    .served
                    .take
                    .row_frames(&self.served.model.header.dataset.layout);
                if let Some(f) = frame
                    && !rows.contains(&f)
                {
                    return error(format!(
                        "reset frame {f}: expected a frame of the take from {} to {} (the frames the model's features allow)",
                        rows.start,
                        rows.end.saturating_sub(1)
                    ));
                }
                match Session::with_own(
                    self.served,
                    frame.unwrap_or(self.served.start),
                    self.own_precision,
                ) {
                    Ok((fresh, used)) => {
                        let lockstep = self.lockstep;
                        let settings = self.controller.settings;
                        *self = fresh;
                        self.lockstep = lockstep;
                        self.controller.settings = settings;
                        (vec![ServerMessage::Reset { frame: used }], 0)
                    }
                    Err(e) => error(format!("reset: {e:#}")),
                }
            }
            ClientCommand::Settings { settings } => {
                let parsed = match settings {
                    Some(change) if !change.is_object() => {
                        return error(
                            "settings: expected an object of ControlSettings fields".to_owned(),
                        );
                    }
                    Some(change) => match self.controller.settings.overridden_by(&change) {
                        Ok(s) => s,
                        Err(e) => return error(format!("settings: {e}")),
                    },
                    None => self.controller.settings,
                };
                if let Err(e) = parsed.validate() {
                    return error(format!("settings: {e}"));
                }
                self.controller.settings = parsed;
                (vec![ServerMessage::Settings { settings: parsed }], 0)
            }
            ClientCommand::Mode { lockstep } => {
                self.lockstep = lockstep;
                (
                    vec![ServerMessage::Mode {
                        mode: mode_name(lockstep),
                    }],
                    0,
                )
            }
            ClientCommand::Tick { frames } => {
                let frames = frames.unwrap_or(1);
                if !self.lockstep {
                    return error(
                        "tick is for lock-step mode: send {\"cmd\": \"mode\", \"lockstep\": true} first"
                            .to_owned(),
                    );
                }
                if frames == 0 || frames > MAX_TICK_FRAMES {
                    return error(format!(
                        "tick frames {frames}: expected 1 to {MAX_TICK_FRAMES}"
                    ));
                }
                (Vec::new(), frames)
            }
        }
    }

    /// Drives one frame on the session's own predictor and returns its pose message (the
    /// server drives many sessions at once with [`step_sessions`]; the frame is the same).
    pub fn step(&mut self) -> ServerMessage {
        let input = self.next_input();
        self.controller.step(&input);
        self.pose_message()
    }

    /// What the client asked for the next frame (a punch is passed on once).
    fn next_input(&mut self) -> ControlInput {
        let local = self.controller.state.current;
        let [x, z] = self.velocity;
        let velocity = Vec3::new(x, 0.0, z);
        ControlInput {
            velocity: match self.velocity_space {
                Space::Character => local.rotation() * velocity,
                Space::World => velocity,
            },
            punch: self.punch.take(),
            facing: self.facing.take(),
        }
    }

    /// The pose message of the frame just driven.
    fn pose_message(&mut self) -> ServerMessage {
        self.frame += 1;
        let pose = self.controller.pose();
        std::mem::swap(&mut self.previous, &mut self.rotations);
        locals_from_positions(
            &self.served.skeleton,
            &pose.positions,
            (!self.previous.is_empty()).then_some(self.previous.as_slice()),
            &mut self.rotations,
        );
        ServerMessage::Pose {
            frame: self.frame,
            root: Root {
                position: pose.local.origin.to_array(),
                yaw: pose.local.yaw,
            },
            joints: pose.positions.iter().map(Vec3::to_array).collect(),
            rotations: self.rotations.iter().map(Quat::to_array).collect(),
            contacts: pose.contacts,
            gating: self.controller.alpha.clone(),
            punches: [0, 1].map(|h| self.controller.punch_target(h).map(|t| t.to_array())),
            refused: self.controller.guard_report.events as u64,
            recovery_frames: self.controller.guard_report.frames_in_recovery() as u64,
        }
    }
}

/// The network's rows of one batch of sessions.
#[derive(Default)]
pub struct BatchRows {
    x: Vec<f32>,
    g: Vec<f32>,
    clamps: Vec<Option<f32>>,
    y: Vec<f32>,
    alpha: Vec<f32>,
}

/// A session with its prediction (`y`, `alpha`), and the pose it gives.
type Finishing<'s, 'm> = (
    &'s mut Session<'m>,
    &'s [f32],
    &'s [f32],
    Option<ServerMessage>,
);

/// Runs `f` on every item, the items split in contiguous shares over the cores.
fn on_cores<T: Send>(items: &mut [T], f: impl Fn(&mut T) + Sync) {
    let cores = std::thread::available_parallelism().map_or(1, usize::from);
    let per = items
        .len()
        .div_ceil(cores.min(items.len() / 4).max(1))
        .max(1);
    std::thread::scope(|scope| {
        let mut shares = items.chunks_mut(per);
        let first = shares.next();
        for share in shares {
            let f = &f;
            scope.spawn(move || share.iter_mut().for_each(f));
        }
        if let Some(share) = first {
            share.iter_mut().for_each(&f);
        }
    });
}

/// Drives one frame of every session in `sessions` with one batched pass of the network
/// (all on `served`'s model) and returns their pose messages in order: each the message
/// [`Session::step`] would have given, bit for bit. The sessions' own work before and after
/// the network (features, the guard, the foot lock, the pose) is split over the cores.
pub fn step_sessions(
    sessions: &mut [&mut Session<'_>],
    batch: &mut BatchPredictor<'_>,
    rows: &mut BatchRows,
) -> Vec<ServerMessage> {
    let Some(first) = sessions.first() else {
        return Vec::new();
    };
    let d = first.served.model.network.dims;
    on_cores(sessions, |s| {
        let input = s.next_input();
        s.controller.prepare_step(&input);
    });
    rows.x.clear();
    rows.g.clear();
    rows.clamps.clear();
    for s in sessions.iter() {
        let (x, g, clamp) = s.controller.prepared();
        rows.x.extend_from_slice(x);
        rows.g.extend_from_slice(g);
        rows.clamps.push(clamp);
    }
    let n = sessions.len();
    rows.y.resize(n * d.y, 0.0);
    rows.alpha.resize(n * d.experts, 0.0);
    batch.predict(&rows.x, &rows.g, &rows.clamps, &mut rows.y, &mut rows.alpha);
    let mut done: Vec<Finishing<'_, '_>> = sessions
        .iter_mut()
        .zip(rows.y.chunks_exact(d.y))
        .zip(rows.alpha.chunks_exact(d.experts))
        .map(|((s, y), a)| (&mut **s, y, a, None))
        .collect();
    on_cores(&mut done, |(s, y, a, pose)| {
        s.controller.finish_step(y, a);
        *pose = Some(s.pose_message());
    });
    done.into_iter()
        .filter_map(|(_, _, _, pose)| pose)
        .collect()
}

/// What a finished server reports.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ServeSummary {
    /// Clients served.
    pub clients: usize,
    /// Frames driven over all clients.
    pub frames: u64,
    /// How long each real-time tick took, seconds (driving every real-time session one
    /// frame and handing the poses to the sockets; the last [`TICKS_KEPT`] ticks).
    pub tick_s: Vec<f32>,
}

/// Real-time ticks whose durations the summary keeps.
pub const TICKS_KEPT: usize = 1 << 20;
/// Lock-step rounds driven before the stage looks at its sockets and clock again.
const LOCKSTEP_ROUNDS: usize = 8;
/// A client whose socket takes nothing for this long is dropped.
const STALLED: Duration = Duration::from_secs(5);
/// How often an idle stage looks at its sockets.
const POLL: Duration = Duration::from_millis(1);
/// How often it looks while a lock-step client may be waiting for a pose.
const LOCKSTEP_POLL: Duration = Duration::from_micros(100);
/// For this long after it drove a lock-step frame, the stage only yields between looks
/// (the client's next tick is a round trip away), then naps again.
const LOCKSTEP_SPIN: Duration = Duration::from_millis(2);

/// A message as the text frame sent (an error message if it cannot be written).
fn to_text(message: &ServerMessage) -> Message {
    Message::text(serde_json::to_string(message).unwrap_or_else(|e| {
        format!("{{\"type\":\"error\",\"message\":\"the reply could not be written: {e}\"}}")
    }))
}

/// True for the read errors that only mean "nothing yet".
fn would_block(e: &tungstenite::Error) -> bool {
    matches!(e, tungstenite::Error::Io(io) if matches!(io.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut))
}

/// A connected client on the stage: its socket (non-blocking) and session.
struct Client<'m> {
    peer: SocketAddr,
    ws: WebSocket<TcpStream>,
    session: Session<'m>,
    /// Frames of lock-step ticks asked and not yet driven; the client's next messages wait
    /// until they are, so that replies keep the order of the messages.
    pending: u32,
    /// Since when its socket has taken nothing, if it is stalled.
    blocked_since: Option<Instant>,
    /// Why it is leaving, once it is.
    leaving: Option<String>,
    /// Its first real-time frame is due one frame after it joined, as on its own clock.
    first_due: Instant,
}

impl Client<'_> {
    /// Queues a message; a socket that is full keeps it for the next flush.
    fn send(&mut self, message: &ServerMessage) {
        match self.ws.write(to_text(message)) {
            Ok(()) => {}
            Err(e) if would_block(&e) => {}
            Err(e) => self.leave(format!("{e}")),
        }
    }

    fn leave(&mut self, why: String) {
        self.leaving.get_or_insert(why);
    }

    /// Reads the client's messages until it has none, or asks for frames.
    fn read(&mut self) {
        while self.pending == 0 && self.leaving.is_none() {
            match self.ws.read() {
                Ok(Message::Text(text)) => {
                    let (replies, frames) = self.session.handle(text.as_str());
                    for r in &replies {
                        self.send(r);
                    }
                    self.pending = frames;
                }
                Ok(Message::Binary(_)) => self.send(&ServerMessage::Error {
                    message: "binary messages are not understood: send JSON text".to_owned(),
                }),
                Ok(Message::Close(_)) => self.leave("closed".to_owned()),
                Ok(_) => {}
                Err(e) if would_block(&e) => return,
                Err(e) => self.leave(format!("{e}")),
            }
        }
    }

    /// Sends what is queued; marks a client whose socket stays full as stalled.
    fn flush(&mut self, now: Instant) {
        match self.ws.flush() {
            Ok(()) => self.blocked_since = None,
            Err(e) if would_block(&e) => {
                let since = *self.blocked_since.get_or_insert(now);
                if now.duration_since(since) > STALLED {
                    self.leave(format!("stalled: its socket took nothing for {STALLED:?}"));
                }
            }
            Err(e) => self.leave(format!("{e}")),
        }
    }
}

/// Drives one frame of the chosen clients in one batch and queues their poses.
fn drive(
    clients: &mut [Client<'_>],
    chosen: impl Fn(&Client<'_>) -> bool,
    batch: &mut BatchPredictor<'_>,
    rows: &mut BatchRows,
) -> usize {
    let mut picked: Vec<&mut Client<'_>> = clients
        .iter_mut()
        .filter(|c| c.leaving.is_none() && chosen(c))
        .collect();
    let mut sessions: Vec<&mut Session<'_>> = picked.iter_mut().map(|c| &mut c.session).collect();
    let poses = step_sessions(&mut sessions, batch, rows);
    let mut sends: Vec<(&mut Client<'_>, &ServerMessage)> =
        picked.into_iter().zip(&poses).collect();
    on_cores(&mut sends, |(c, pose)| c.send(pose));
    poses.len()
}

/// The stage: every client's session in one thread, their sockets non-blocking. Each turn
/// it takes in new clients, reads what clients sent, drives the lock-step frames asked (one
/// batch per round over every client with frames due) and, on the clock, one real-time
/// frame of every real-time client in one batch, then flushes the sockets.
fn stage(
    served: &Served,
    incoming: &std::sync::mpsc::Receiver<(WebSocket<TcpStream>, SocketAddr)>,
    stop: &AtomicBool,
    active: &AtomicUsize,
) -> ServeSummary {
    let mut summary = ServeSummary::default();
    let threads = std::thread::available_parallelism().map_or(1, usize::from);
    let mut batch = BatchPredictor::new(&served.model, threads, served.precision);
    let mut rows = BatchRows::default();
    let mut clients: Vec<Client<'_>> = Vec::new();
    let tick = Duration::from_secs_f64(served.frame_time_s);
    let mut next = Instant::now() + tick;
    let mut last_lockstep: Option<Instant> = None;
    loop {
        let stopping = stop.load(Ordering::SeqCst);
        while let Ok((ws, peer)) = incoming.try_recv() {
            if let Err(e) = ws.get_ref().set_nonblocking(true) {
                log::info!("serve: client {peer} left: {e}");
                active.fetch_sub(1, Ordering::SeqCst);
                continue;
            }
            match Session::batched(served, served.start) {
                Ok((session, _)) => {
                    let mut c = Client {
                        peer,
                        ws,
                        session,
                        pending: 0,
                        blocked_since: None,
                        leaving: None,
                        first_due: Instant::now() + tick,
                    };
                    c.send(&c.session.hello());
                    clients.push(c);
                }
                Err(e) => {
                    log::warn!("serve: client {peer}: {e:#}");
                    active.fetch_sub(1, Ordering::SeqCst);
                }
            }
        }
        if stopping {
            for c in &mut clients {
                let _ = c.ws.close(None);
                let _ = c.ws.flush();
                c.leave("the server stopped".to_owned());
            }
        }
        for c in &mut clients {
            c.read();
        }
        // Lock-step frames, in rounds, until the real-time clock is due.
        for _ in 0..LOCKSTEP_ROUNDS {
            if Instant::now() >= next && clients.iter().any(|c| !c.session.lockstep()) {
                break;
            }
            let driven = drive(
                &mut clients,
                |c| c.session.lockstep() && c.pending > 0,
                &mut batch,
                &mut rows,
            );
            if driven == 0 {
                break;
            }
            last_lockstep = Some(Instant::now());
            summary.frames += driven as u64;
            for c in &mut clients {
                if c.session.lockstep() && c.pending > 0 {
                    c.pending -= 1;
                }
            }
        }
        let now = Instant::now();
        let mut ticked = None;
        if now >= next {
            let driven = drive(
                &mut clients,
                |c| !c.session.lockstep() && now >= c.first_due,
                &mut batch,
                &mut rows,
            );
            summary.frames += driven as u64;
            next += tick;
            // Far behind (a stalled machine): catch up by skipping, not by bursting.
            if Instant::now() > next + tick * 5 {
                next = Instant::now() + tick;
            }
            ticked = (driven > 0).then_some(now);
        }
        let now = Instant::now();
        for c in &mut clients {
            c.flush(now);
        }
        // A real-time tick lasts until its poses are handed to the sockets.
        if let Some(started) = ticked
            && summary.tick_s.len() < TICKS_KEPT
        {
            summary.tick_s.push(started.elapsed().as_secs_f32());
        }
        clients.retain(|c| {
            let Some(why) = &c.leaving else {
                return true;
            };
            log::info!("serve: client {} left: {why}", c.peer);
            summary.clients += 1;
            active.fetch_sub(1, Ordering::SeqCst);
            false
        });
        if stopping {
            return summary;
        }
        if !clients.iter().any(|c| c.pending > 0) {
            if last_lockstep.is_some_and(|t| t.elapsed() < LOCKSTEP_SPIN) {
                // Lock-step clients are ticking: their next tick is a round trip away.
                std::thread::yield_now();
            } else {
                // A lock-step client waits for its tick's pose: look again soon.
                let nap = if clients.iter().any(|c| c.session.lockstep()) {
                    LOCKSTEP_POLL
                } else {
                    POLL
                };
                let until = next.saturating_duration_since(Instant::now());
                std::thread::sleep(until.min(nap));
            }
        }
    }
}

/// Accepts clients on `listener` until `stop` is set, at most `max_clients` at once: the
/// handshake on a short-lived thread of its own, then the client joins the stage (one
/// thread driving every session; see [`stage`]).
pub fn serve(
    listener: &TcpListener,
    served: &Arc<Served>,
    stop: &Arc<AtomicBool>,
    max_clients: usize,
) -> anyhow::Result<ServeSummary> {
    listener.set_nonblocking(true)?;
    let active = Arc::new(AtomicUsize::new(0));
    let (to_stage, incoming) = std::sync::mpsc::channel();
    std::thread::scope(|scope| {
        let stage = std::thread::Builder::new()
            .name("ringside-serve-stage".to_owned())
            .spawn_scoped(scope, {
                let active = active.clone();
                move || stage(served, &incoming, stop, &active)
            })?;
        let mut next_id = 0usize;
        let accepted: anyhow::Result<()> = loop {
            if stop.load(Ordering::SeqCst) || stage.is_finished() {
                break Ok(());
            }
            match listener.accept() {
                Ok((stream, peer)) => {
                    next_id += 1;
                    if let Err(e) = stream.set_nonblocking(false) {
                        log::info!("serve: {peer}: {e}");
                        continue;
                    }
                    if active.load(Ordering::SeqCst) >= max_clients {
                        log::warn!("serve: {peer} refused, {max_clients} clients already");
                        let _ = stream.set_read_timeout(Some(Duration::from_secs(5)));
                        if let Ok(mut ws) = tungstenite::accept(stream) {
                            let _ = ws.send(to_text(&ServerMessage::Error {
                                message: format!("the server is full ({max_clients} clients)"),
                            }));
                            let _ = ws.close(None);
                            let _ = ws.flush();
                        }
                        continue;
                    }
                    active.fetch_add(1, Ordering::SeqCst);
                    let (to_stage, joining) = (to_stage.clone(), active.clone());
                    let handshake = std::thread::Builder::new()
                        .name(format!("ringside-serve-handshake-{next_id}"))
                        .spawn(move || {
                            let joined = (|| -> anyhow::Result<()> {
                                stream.set_nodelay(true)?;
                                stream.set_read_timeout(Some(Duration::from_secs(5)))?;
                                stream.set_write_timeout(Some(Duration::from_secs(2)))?;
                                let ws = tungstenite::accept(stream)
                                    .map_err(|e| anyhow::anyhow!("handshake: {e}"))?;
                                to_stage
                                    .send((ws, peer))
                                    .map_err(|_| anyhow::anyhow!("the server is stopping"))
                            })();
                            if let Err(e) = joined {
                                log::info!("serve: client {peer} left: {e:#}");
                                joining.fetch_sub(1, Ordering::SeqCst);
                            }
                        });
                    if let Err(e) = handshake {
                        log::warn!("serve: {peer}: no thread for the handshake: {e}");
                        active.fetch_sub(1, Ordering::SeqCst);
                    }
                }
                Err(e) if e.kind() == ErrorKind::WouldBlock => {
                    std::thread::sleep(Duration::from_millis(20));
                }
                Err(e) => break Err(e).context("accepting a client"),
            }
        };
        stop.store(true, Ordering::SeqCst);
        let summary = stage
            .join()
            .map_err(|_| anyhow::anyhow!("the serve stage panicked"))?;
        accepted.map(|()| summary)
    })
}

/// Runs `ringside serve`.
pub fn run(args: &ServeArgs) -> anyhow::Result<ExitCode> {
    let take = args.take.clone().unwrap_or_else(crate::default_take);
    let mut served = Served::load(&args.model, &take, args.start)?;
    if args.bf16 {
        served.precision = Precision::Bf16;
    }
    served.control = args.control.settings_over(served.control)?;
    let served = Arc::new(served);
    let addr = args
        .listen
        .unwrap_or_else(|| SocketAddr::from(([127, 0, 0, 1], args.port)));
    let listener = TcpListener::bind(addr).with_context(|| format!("listening on {addr}"))?;
    let bound = listener.local_addr()?;
    if !bound.ip().is_loopback() {
        eprintln!(
            "warning: listening on {bound}: other machines can connect, with no authentication"
        );
    }
    println!(
        "serving {} from frame {} of {} on ws://{bound} (Ctrl-C stops)",
        args.model.display(),
        served.start,
        take.display()
    );
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    ctrlc::set_handler(move || flag.store(true, Ordering::SeqCst))
        .context("installing the Ctrl-C handler")?;
    let summary = serve(&listener, &served, &stop, args.max_clients.max(1))?;
    println!(
        "stopped: {} clients served, {} frames driven",
        summary.clients, summary.frames
    );
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Commands parse from the JSON of docs/commands.md; unknown commands and fields are refused.
    #[test]
    fn commands_parse_as_the_protocol_says() {
        let c: ClientCommand =
            serde_json::from_str(r#"{"cmd": "step", "velocity": [0, 0.5]}"#).expect("step");
        assert_eq!(
            c,
            ClientCommand::Step {
                velocity: [0.0, 0.5],
                space: Space::Character,
            }
        );
        let c: ClientCommand =
            serde_json::from_str(r#"{"cmd": "step", "velocity": [0.3, -0.4], "space": "world"}"#)
                .expect("a world step");
        assert_eq!(
            c,
            ClientCommand::Step {
                velocity: [0.3, -0.4],
                space: Space::World,
            }
        );
        let c: ClientCommand =
            serde_json::from_str(r#"{"cmd": "punch", "hand": "left", "target": [0.1, 1.4, 0.6]}"#)
                .expect("punch");
        assert!(matches!(
            c,
            ClientCommand::Punch {
                hand: Hand::Left,
                space: Space::Character,
                ..
            }
        ));
        let c: ClientCommand =
            serde_json::from_str(r#"{"cmd": "face", "direction": [1, 0]}"#).expect("face");
        assert_eq!(
            c,
            ClientCommand::Face {
                direction: [1.0, 0.0],
                space: Space::Character,
            }
        );
        let c: ClientCommand = serde_json::from_str(r#"{"cmd": "tick"}"#).expect("tick");
        assert_eq!(c, ClientCommand::Tick { frames: None });
        assert!(serde_json::from_str::<ClientCommand>(r#"{"cmd": "jump"}"#).is_err());
        assert!(
            serde_json::from_str::<ClientCommand>(r#"{"cmd": "step", "velocity": [0, 1], "x": 1}"#)
                .is_err()
        );
        assert!(
            serde_json::from_str::<ClientCommand>(r#"{"cmd": "step", "velocity": [NaN, 0]}"#)
                .is_err()
        );
    }
}
