//! The motion script of a sparring session: when each foot swings and each punch is thrown,
//! decided from the seed before any pose is computed.

use glam::{Vec2, Vec3};

use crate::annotate::vocabulary::{PunchKind, StepDirection};
use crate::rig::side::Side;
use crate::rng::Rng;

/// Guard stance in the heading frame (x = left, z = forward), metres, per foot.
pub const STANCE: [Vec2; 2] = [Vec2::new(0.13, 0.21), Vec2::new(-0.13, -0.21)];
/// Foot yaw relative to the heading, radians (lead foot slightly in, rear foot turned out).
pub const FOOT_YAW: [f32; 2] = [-0.25, -0.85];

/// One foot swing.
#[derive(Clone, Debug)]
pub struct Swing {
    /// The foot.
    pub foot: Side,
    /// Last contact frame before the swing.
    pub lift: usize,
    /// First contact frame after it.
    pub land: usize,
    /// Ankle position (x, z) at lift.
    pub from: Vec2,
    /// Ankle position (x, z) at landing.
    pub to: Vec2,
    /// Foot yaw at lift and at landing.
    pub yaw: (f32, f32),
    /// Peak lift of the ankle, metres.
    pub height: f32,
    /// Class of the step.
    pub direction: StepDirection,
}

/// One punch before its target is placed.
#[derive(Clone, Debug)]
pub struct PunchPlan {
    /// The hand.
    pub hand: Side,
    /// Kind.
    pub kind: PunchKind,
    /// Start, apex and end frames.
    pub start: usize,
    /// Frame of full extension.
    pub apex: usize,
    /// Back in guard.
    pub end: usize,
    /// A too-slow half punch.
    pub half: bool,
    /// Narrow aiming ([`crate::synth::SynthParams::target_volume`] `None`): desired target
    /// height over the boxer's height (head ~0.9, body ~0.65).
    pub height_fraction: f32,
    /// Narrow aiming: desired lateral target offset in the heading frame, metres.
    pub lateral_m: f32,
    /// Narrow aiming: shoulder-to-target distance over arm length at the apex.
    pub extension: f32,
    /// Aiming over a target volume: fractions along x, y and z of the hand's box (see
    /// [`crate::synth::SynthParams::target_volume`]), in the character-local frame of the apex.
    pub aim: [f32; 3],
    /// How far the upper body bends towards the target at the apex: the horizontal
    /// direction of the bend times its angle in radians (filled when the target lies beyond
    /// the arm's reach).
    pub bend: Vec3,
    /// How far the hips sink at the apex for a low target, metres.
    pub sink_m: f32,
    /// Target, world (filled once the torso is known).
    pub target: Vec3,
    /// Aiming over a target volume: how far the aimed point lay beyond reach, metres.
    pub beyond_reach_m: f32,
    /// The wrist's guard position when the punch starts, world (filled with the target).
    pub from: Vec3,
}

/// Heading changes (pivots) as (frame, new heading) in order.
pub type Headings = Vec<(usize, f32)>;

/// The whole script.
#[derive(Clone, Debug, Default)]
pub struct Script {
    /// Foot swings in lift order.
    pub swings: Vec<Swing>,
    /// Punches in start order.
    pub punches: Vec<PunchPlan>,
    /// Heading over time: starts at 0; a pivot sets a new heading from its landing frame.
    pub headings: Headings,
}

fn rotate(v: Vec2, yaw: f32) -> Vec2 {
    // Rotation about +Y by yaw maps (x, z) to (x cos + z sin, -x sin + z cos).
    let (s, c) = yaw.sin_cos();
    Vec2::new(v.x * c + v.y * s, -v.x * s + v.y * c)
}

/// Heading-frame vector to world (x, z).
#[must_use]
pub fn heading_to_world(v: Vec2, heading: f32) -> Vec2 {
    rotate(v, heading)
}

struct Planner<'a> {
    rng: &'a mut Rng,
    script: Script,
    feet: [Vec2; 2],
    foot_yaw: [f32; 2],
    heading: f32,
    hand_free: [usize; 2],
    feet_free: usize,
    half_fraction: f32,
    frames: usize,
    /// Aim over a target volume (else the narrow aiming of the first synthesizer).
    wide: bool,
}

impl Planner<'_> {
    fn punch(&mut self, hand: Side, kind: PunchKind, start: usize) -> Option<usize> {
        let start = start.max(self.hand_free[hand.index()]);
        // Half punches are slow straight punches (the real keep-or-drop case).
        let straight = matches!(kind, PunchKind::Jab | PunchKind::Cross);
        let half = straight && self.rng.chance(self.half_fraction * 1.5);
        let (base, spread) = match kind {
            PunchKind::Jab => (22.0, 4.0),
            PunchKind::Cross => (26.0, 4.0),
            PunchKind::Hook => (31.0, 5.0),
            PunchKind::Uppercut => (30.0, 5.0),
        };
        let mut duration = self.rng.range(base - spread, base + spread);
        if half {
            duration *= 1.9;
        }
        let duration = (duration.round() as usize).clamp(15, 45);
        let end = start + duration;
        if end + 2 >= self.frames {
            return None;
        }
        let apex_at = if half { 0.5 } else { 0.42 };
        let apex = start + (duration as f32 * apex_at).round() as usize;
        // Both ways of aiming draw the same four numbers, so a seed plans the same session
        // either way.
        let (mut height_fraction, mut lateral_m, mut extension) = (0.0, 0.0, 0.0);
        let mut aim = [0.0; 3];
        if self.wide {
            // Where in the hand's target box (fractions along x, y, z; `outer` from the
            // body's centre line towards the hand's own side) the punch aims: straight
            // punches at the head or the body over most of the box's depth, hooks at its
            // wide and near part, uppercuts low and near. Together they cover the box.
            let body = self.rng.chance(0.3);
            let (outer, up, forward) = match kind {
                PunchKind::Jab | PunchKind::Cross => (
                    self.rng.range(0.0, 1.0),
                    if body {
                        self.rng.range(0.0, 0.4)
                    } else {
                        self.rng.range(0.3, 1.0)
                    },
                    self.rng.range(0.2, 1.0),
                ),
                PunchKind::Hook => (
                    self.rng.range(0.4, 1.0),
                    self.rng.range(0.1, 1.0),
                    self.rng.range(0.0, 1.0),
                ),
                PunchKind::Uppercut => (
                    self.rng.range(0.0, 0.7),
                    self.rng.range(0.0, 0.6),
                    self.rng.range(0.0, 0.7),
                ),
            };
            // Drawn uniformly, a box's faces and corners get few targets (a corner's
            // neighbourhood holds an eighth of what an inner point's does), so a model
            // trained on them misses there; each fraction is pushed out towards the nearer
            // face, the more the nearer it already is.
            let (outer, up, forward) = (to_faces(outer), to_faces(up), to_faces(forward));
            let across = if hand == Side::Left {
                outer
            } else {
                1.0 - outer
            };
            aim = [across, up, if half { forward * 0.6 } else { forward }];
        } else {
            let body = self.rng.chance(0.25);
            height_fraction = match kind {
                PunchKind::Uppercut => self.rng.range(0.78, 0.86),
                _ if body => self.rng.range(0.60, 0.72),
                _ => self.rng.range(0.86, 0.93),
            };
            lateral_m = match kind {
                PunchKind::Hook => -hand.sign() * self.rng.range(-0.02, 0.10),
                _ => -hand.sign() * self.rng.range(0.0, 0.12),
            };
            extension = match kind {
                PunchKind::Jab | PunchKind::Cross => self.rng.range(0.88, 0.96),
                PunchKind::Hook => self.rng.range(0.70, 0.80),
                PunchKind::Uppercut => self.rng.range(0.68, 0.78),
            };
            if half {
                extension *= 0.8;
            }
        }
        self.script.punches.push(PunchPlan {
            hand,
            kind,
            start,
            apex,
            end,
            half,
            height_fraction,
            lateral_m,
            extension,
            aim,
            bend: Vec3::ZERO,
            sink_m: 0.0,
            target: Vec3::ZERO,
            beyond_reach_m: 0.0,
            from: Vec3::ZERO,
        });
        // Over a wide volume, a few frames back in guard before the same hand punches again
        // (without them two long punches run into each other, for the detector as for a
        // boxer).
        self.hand_free[hand.index()] = end + if self.wide { 4 } else { 1 };
        Some(apex)
    }

    /// One foot swing; returns its landing frame.
    fn swing(
        &mut self,
        foot: Side,
        lift: usize,
        delta_world: Vec2,
        direction: StepDirection,
    ) -> usize {
        let d = self.rng.int(15, 25);
        let land = lift + d;
        let i = foot.index();
        let from = self.feet[i];
        let to = from + delta_world;
        let yaw_to = self.heading + FOOT_YAW[i];
        self.script.swings.push(Swing {
            foot,
            lift,
            land,
            from,
            to,
            yaw: (self.foot_yaw[i], yaw_to),
            height: self.rng.range(0.04, 0.08),
            direction,
        });
        self.feet[i] = to;
        self.foot_yaw[i] = yaw_to;
        land
    }

    /// A two-foot step starting at `t`; returns the frame both feet are down again.
    fn step(&mut self, t: usize) -> Option<usize> {
        let t = t.max(self.feet_free);
        if t + 60 >= self.frames {
            return None;
        }
        let centre = (self.feet[0] + self.feet[1]) * 0.5;
        let toward_centre = rotate(-centre, -self.heading);
        let mut direction = match self.rng.int(0, 9) {
            0..=2 => StepDirection::Forward,
            3..=5 => StepDirection::Back,
            6 => StepDirection::Left,
            7 => StepDirection::Right,
            _ => StepDirection::Pivot,
        };
        if centre.length() > 1.2 {
            // Drift back to the middle of the ring.
            direction = if toward_centre.y.abs() > toward_centre.x.abs() {
                if toward_centre.y > 0.0 {
                    StepDirection::Forward
                } else {
                    StepDirection::Back
                }
            } else if toward_centre.x > 0.0 {
                StepDirection::Left
            } else {
                StepDirection::Right
            };
        }
        let length = self.rng.range(0.14, 0.28);
        let local = match direction {
            StepDirection::Forward => Vec2::new(0.0, length),
            StepDirection::Back => Vec2::new(0.0, -length),
            StepDirection::Left => Vec2::new(length, 0.0),
            StepDirection::Right => Vec2::new(-length, 0.0),
            StepDirection::Pivot => Vec2::ZERO,
        };
        let first = match direction {
            StepDirection::Forward | StepDirection::Left => Side::Left,
            StepDirection::Back | StepDirection::Right | StepDirection::Pivot => Side::Right,
        };
        if direction == StepDirection::Pivot {
            // The rear foot swings round the lead foot; the heading turns with it.
            let angle = self.rng.range(0.3, 0.6) * if self.rng.chance(0.5) { 1.0 } else { -1.0 };
            let lead = self.feet[0];
            let rear = self.feet[1];
            let new_rear = lead + rotate(rear - lead, angle);
            self.heading += angle;
            let land = self.swing(Side::Right, t, new_rear - rear, StepDirection::Pivot);
            self.script.headings.push((land, self.heading));
            // The lead foot re-aligns with a short step in place.
            let lift2 = land + self.rng.int(2, 6);
            let adjust = heading_to_world(STANCE[0], self.heading)
                + (new_rear - heading_to_world(STANCE[1], self.heading))
                - lead;
            let land2 = self.swing(Side::Left, lift2, adjust, StepDirection::Pivot);
            self.feet_free = land2 + 2;
            return Some(land2);
        }
        let delta = heading_to_world(local, self.heading);
        let land1 = self.swing(first, t, delta, direction);
        let lift2 = land1 + self.rng.int(1, 4);
        let land2 = self.swing(first.other(), lift2, delta, direction);
        self.feet_free = land2 + 2;
        Some(land2)
    }
}

/// Plans a session of `frames` frames.
#[must_use]
pub fn plan(rng: &mut Rng, frames: usize, half_fraction: f32, wide: bool) -> Script {
    let mut p = Planner {
        rng,
        script: Script::default(),
        feet: [STANCE[0], STANCE[1]],
        foot_yaw: FOOT_YAW,
        heading: 0.0,
        hand_free: [0, 0],
        feet_free: 0,
        half_fraction,
        frames,
        wide,
    };
    p.script.headings.push((0, 0.0));
    let mut t = 30usize;
    while t + 60 < frames {
        let action = p.rng.int(0, 99);
        let next = match action {
            // Pause: guard up, breathing, small weight shifts.
            0..=33 => Some(t + p.rng.int(20, 70)),
            34..=47 => p.punch(Side::Left, PunchKind::Jab, t),
            48..=53 => p.punch(Side::Right, PunchKind::Cross, t),
            54..=57 => {
                let hand = if p.rng.chance(0.6) {
                    Side::Left
                } else {
                    Side::Right
                };
                p.punch(hand, PunchKind::Hook, t)
            }
            58..=61 => {
                let hand = if p.rng.chance(0.5) {
                    Side::Left
                } else {
                    Side::Right
                };
                p.punch(hand, PunchKind::Uppercut, t)
            }
            62..=68 => {
                // 1-2.
                p.punch(Side::Left, PunchKind::Jab, t)
                    .and_then(|apex| p.punch(Side::Right, PunchKind::Cross, apex + 2))
            }
            69..=72 => {
                // 1-2-3.
                p.punch(Side::Left, PunchKind::Jab, t)
                    .and_then(|apex| p.punch(Side::Right, PunchKind::Cross, apex + 2))
                    .and_then(|apex| p.punch(Side::Left, PunchKind::Hook, apex + 3))
            }
            73..=90 => p.step(t),
            _ => {
                // Punch while stepping.
                let start = t.max(p.feet_free);
                p.step(start).and_then(|_| {
                    let hand = if p.rng.chance(0.6) {
                        Side::Left
                    } else {
                        Side::Right
                    };
                    let kind = if hand == Side::Left {
                        PunchKind::Jab
                    } else {
                        PunchKind::Cross
                    };
                    let at = start + p.rng.int(4, 14);
                    p.punch(hand, kind, at)
                })
            }
        };
        let Some(next) = next else { break };
        let gap = p.rng.int(4, 20);
        t = next.max(t + 1) + gap;
    }
    p.script.punches.sort_by_key(|q| q.start);
    p.script.swings.sort_by_key(|s| s.lift);
    p.script
}

/// A fraction of a box (0..=1) moved towards the nearer face: `0.5 +- 0.5 |2u - 1|^0.6`,
/// so a uniform draw puts about a third of its mass in the outer fifth at each end
/// (uniform: a fifth), and nothing leaves the box.
fn to_faces(u: f32) -> f32 {
    let c = 2.0 * u.clamp(0.0, 1.0) - 1.0;
    0.5 + 0.5 * c.signum() * c.abs().powf(0.6)
}
