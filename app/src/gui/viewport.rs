//! The 3D viewport: floor grid, the body (limbs as shaded capsules, left and right in two
//! tints, far ones first, with a shadow on the floor), contacts, character-local frame,
//! trajectory window, punch targets, and the original-vs-cleaned ghost, painted with
//! egui's painter.

use egui::{Color32, Pos2, Sense, Stroke, Ui};
use glam::Vec3;
use ringside_core::annotate::Track;
use ringside_core::kinematics::local_frame::LocalFrame;
use serde::{Deserialize, Serialize};

use super::camera::{OrbitCamera, Projection};
use super::document::Document;
use super::driving::DriveJob;
use super::theme;

/// What the viewport shows (saved between runs).
// Independent on/off toggles of a view, not a state machine in disguise.
#[allow(clippy::struct_excessive_bools)]
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ViewOptions {
    /// Keep the camera on the character.
    pub follow: bool,
    /// Draw the source skeleton faintly behind the cleaned one.
    pub ghost: bool,
    /// Colour planted feet.
    pub show_contacts: bool,
    /// Draw the root/facing arrow.
    pub show_local_frame: bool,
    /// Draw trajectory samples.
    pub show_trajectory: bool,
    /// The timeline scrolls to keep a moving playhead on screen.
    pub timeline_follows: bool,
    /// Trajectory half-width, frames.
    pub window_frames: usize,
    /// Trajectory sample step, frames.
    pub step_frames: usize,
}

impl Default for ViewOptions {
    fn default() -> Self {
        Self {
            follow: true,
            ghost: false,
            show_contacts: true,
            show_local_frame: true,
            show_trajectory: true,
            timeline_follows: true,
            window_frames: 14,
            step_frames: 3,
        }
    }
}

fn pos(p: [f32; 2]) -> Pos2 {
    Pos2::new(p[0], p[1])
}

/// Orbit (primary drag), pan (secondary or middle drag) and zoom (wheel); true when the
/// camera moved.
fn camera_input(
    ui: &Ui,
    response: &egui::Response,
    rect: egui::Rect,
    camera: &mut OrbitCamera,
) -> bool {
    let mut moved = false;
    if response.dragged_by(egui::PointerButton::Primary) {
        let d = response.drag_delta();
        camera.orbit(d.x * 0.01, d.y * 0.01);
        moved = true;
    }
    if response.dragged_by(egui::PointerButton::Secondary)
        || response.dragged_by(egui::PointerButton::Middle)
    {
        let d = response.drag_delta();
        camera.pan(d.x / rect.height(), d.y / rect.height());
        moved = true;
    }
    if response.hovered() {
        let scroll = ui.input(|i| i.smooth_scroll_delta.y);
        if scroll != 0.0 {
            camera.zoom((scroll * 0.005).exp());
            moved = true;
        }
    }
    moved
}

/// Draws one frame and handles camera input. Returns true when the camera moved.
pub fn viewport_ui(
    ui: &mut Ui,
    doc: &Document,
    frame: usize,
    camera: &mut OrbitCamera,
    view: &ViewOptions,
) -> bool {
    let (rect, response) = ui.allocate_exact_size(ui.available_size(), Sense::click_and_drag());
    let moved = camera_input(ui, &response, rect, camera);
    let n = doc.clip().joint_count();
    let frame = frame.min(doc.frame_count().saturating_sub(1));
    let positions = &doc.positions()[frame * n..(frame + 1) * n];
    if view.follow {
        let hips = positions[doc.capture.roles.joint(ringside_core::JointRole::Hips)];
        camera.target = [hips.x, 1.0, hips.z];
    }
    let painter = ui.painter_at(rect);
    painter.rect_filled(rect, 0.0, theme::VIEWPORT_BACKGROUND);
    let proj = camera.projection(rect.left(), rect.top(), rect.width(), rect.height());
    draw_grid(&painter, &proj, Vec3::from(camera.target));

    let skeleton = &doc.clip().skeleton;
    // The source under the cleaned frame: the same moment, the trim's start frames later.
    let source_frame = frame + doc.take.label_offset();
    if view.ghost
        && doc.take.cleanup_enabled
        && (source_frame + 1) * n <= doc.source_positions.len()
    {
        let ghost = &doc.source_positions[source_frame * n..(source_frame + 1) * n];
        draw_skeleton(&painter, &proj, skeleton, ghost, theme::GHOST, 1.5);
    }
    let sides = doc.capture.roles.limb_sides(&skeleton.parents());
    draw_body(
        &painter,
        &proj,
        &skeleton.parents(),
        &sides,
        positions,
        doc.contacts().floor_m,
    );

    if view.show_contacts {
        let contacts = doc.contacts();
        for (e, &joint) in contacts.joints.iter().enumerate() {
            if contacts.planted[e].get(frame).copied().unwrap_or(false)
                && let Some(p) = proj.project(positions[joint])
            {
                painter.circle_filled(pos(p), 5.0, theme::PLANTED_FOOT);
            }
        }
    }
    let local: Option<&LocalFrame> = doc.input.frames.get(frame);
    if let (true, Some(lf)) = (view.show_local_frame, local) {
        draw_local_frame(&painter, &proj, lf);
    }
    if view.show_trajectory && view.step_frames > 0 {
        let k = (view.window_frames / view.step_frames) as isize;
        for i in -k..=k {
            let f = frame as isize + i * view.step_frames as isize;
            if f < 0 || f as usize >= doc.frame_count() {
                continue;
            }
            let f = f as usize;
            let color = if i < 0 {
                theme::TRAJECTORY_PAST
            } else {
                theme::TRAJECTORY_FUTURE
            };
            if let Some(lf) = doc.input.frames.get(f)
                && let Some(p) = proj.project(lf.origin)
            {
                painter.circle_filled(pos(p), 2.5, color);
            }
            for arm in &doc.input.arms {
                if let Some(p) = arm.wrist_world.get(f).and_then(|w| proj.project(*w)) {
                    painter.circle_filled(pos(p), 2.0, color.gamma_multiply(0.8));
                }
            }
        }
    }
    // Targets of the punches under way.
    for label in doc
        .labels
        .labels()
        .iter()
        .filter(|l| l.track.is_punch() && l.contains(frame))
    {
        if let Some(p) = label.target_world.and_then(|t| proj.project(Vec3::from(t))) {
            let hand = usize::from(label.track != Track::LeftPunch);
            draw_cross(&painter, pos(p), PUNCH_COLORS[hand]);
        }
    }
    moved
}

/// Draws the driven boxer and handles camera input; a click on the viewport (not a drag)
/// returns a punch request: hand (0 for the primary button, 1 for the secondary) and the
/// clicked point on the plane at `target_height`.
pub fn drive_viewport_ui(
    ui: &mut Ui,
    job: &DriveJob,
    camera: &mut OrbitCamera,
    view: &ViewOptions,
    target_height: f32,
) -> Option<(usize, Vec3)> {
    let (rect, response) = ui.allocate_exact_size(ui.available_size(), Sense::click_and_drag());
    camera_input(ui, &response, rect, camera);
    let state = job.view();
    let painter = ui.painter_at(rect);
    painter.rect_filled(rect, 0.0, theme::VIEWPORT_BACKGROUND);
    if view.follow {
        camera.target = [state.local.origin.x, 1.0, state.local.origin.z];
    }
    let proj = camera.projection(rect.left(), rect.top(), rect.width(), rect.height());
    draw_grid(&painter, &proj, Vec3::from(camera.target));
    if state.positions.len() == job.parents.len() {
        draw_body(
            &painter,
            &proj,
            &job.parents,
            &job.sides,
            &state.positions,
            job.floor_m,
        );
        if view.show_contacts {
            for (e, &joint) in job.foot_joints.iter().enumerate() {
                if state.contacts[e]
                    && let Some(p) = state.positions.get(joint).and_then(|p| proj.project(*p))
                {
                    painter.circle_filled(pos(p), 5.0, theme::PLANTED_FOOT);
                }
            }
        }
    }
    if view.show_local_frame {
        draw_local_frame(&painter, &proj, &state.local);
    }
    for (hand, target) in state.targets.iter().enumerate() {
        if let Some(p) = target.and_then(|t| proj.project(t)) {
            draw_cross(&painter, pos(p), PUNCH_COLORS[hand]);
        }
    }
    let hand = if response.clicked() {
        Some(0)
    } else if response.secondary_clicked() {
        Some(1)
    } else {
        None
    }?;
    let at = response.interact_pointer_pos()?;
    proj.on_plane([at.x, at.y], target_height)
        .map(|t| (hand, t))
}

/// Colours of left and right punch targets.
const PUNCH_COLORS: [Color32; 2] = theme::PUNCH_TARGETS;

fn draw_cross(painter: &egui::Painter, at: Pos2, color: Color32) {
    let s = 7.0;
    painter.line_segment(
        [at - egui::vec2(s, s), at + egui::vec2(s, s)],
        Stroke::new(2.0, color),
    );
    painter.line_segment(
        [at - egui::vec2(s, -s), at + egui::vec2(s, -s)],
        Stroke::new(2.0, color),
    );
}

fn draw_local_frame(painter: &egui::Painter, proj: &Projection, lf: &LocalFrame) {
    if let (Some(a), Some(b)) = (
        proj.project(lf.origin),
        proj.project(lf.origin + lf.facing() * 0.5),
    ) {
        let stroke = Stroke::new(2.0, theme::LOCAL_FRAME);
        painter.circle_stroke(pos(a), 4.0, stroke);
        painter.arrow(pos(a), pos(b) - pos(a), stroke);
    }
}

fn draw_grid(painter: &egui::Painter, proj: &Projection, centre: Vec3) {
    let step = 0.5_f32;
    let half = 10;
    let cx = (centre.x / step).round() * step;
    let cz = (centre.z / step).round() * step;
    let stroke = Stroke::new(1.0, theme::FLOOR_GRID);
    for i in -half..=half {
        let o = i as f32 * step;
        let lines = [
            (
                Vec3::new(cx + o, 0.0, cz - half as f32 * step),
                Vec3::new(cx + o, 0.0, cz + half as f32 * step),
            ),
            (
                Vec3::new(cx - half as f32 * step, 0.0, cz + o),
                Vec3::new(cx + half as f32 * step, 0.0, cz + o),
            ),
        ];
        for (a, b) in lines {
            if let (Some(a), Some(b)) = (proj.project(a), proj.project(b)) {
                painter.line_segment([pos(a), pos(b)], stroke);
            }
        }
    }
}

fn draw_skeleton(
    painter: &egui::Painter,
    proj: &Projection,
    skeleton: &ringside_core::Skeleton,
    positions: &[Vec3],
    color: Color32,
    width: f32,
) {
    draw_bones(painter, proj, &skeleton.parents(), positions, color, width);
}

/// Bones from each joint to its parent, and the joints as dots.
fn draw_bones(
    painter: &egui::Painter,
    proj: &Projection,
    parents: &[Option<usize>],
    positions: &[Vec3],
    color: Color32,
    width: f32,
) {
    let screen: Vec<Option<[f32; 2]>> = positions.iter().map(|p| proj.project(*p)).collect();
    for (j, parent) in parents.iter().enumerate() {
        if let Some(p) = *parent
            && let (Some(a), Some(b)) = (screen[p], screen[j])
        {
            painter.line_segment([pos(a), pos(b)], Stroke::new(width, color));
        }
        if let Some(a) = screen[j] {
            painter.circle_filled(pos(a), width * 0.9, color);
        }
    }
}

/// Limb radius, metres (a forearm's is about 4 cm).
const LIMB_RADIUS_M: f32 = 0.035;

/// The body: each bone a capsule (a dark rim, its side's tint, a lighter core), far bones
/// first so near ones cover them, and under it the bones' shadow on the floor at
/// `floor_y`.
fn draw_body(
    painter: &egui::Painter,
    proj: &Projection,
    parents: &[Option<usize>],
    sides: &[u8],
    positions: &[Vec3],
    floor_y: f32,
) {
    const TINTS: [Color32; 3] = theme::BODY_TINTS;
    let shadow = theme::SHADOW;
    let on_floor = |p: Vec3| Vec3::new(p.x, floor_y + 0.002, p.z);
    let mut bones: Vec<(f32, usize, usize)> = Vec::new();
    for (j, parent) in parents.iter().enumerate() {
        if let Some(p) = *parent
            && p < positions.len()
            && j < positions.len()
        {
            let mid = (positions[p] + positions[j]) * 0.5;
            bones.push((proj.depth(mid), p, j));
        }
    }
    for &(_, a, b) in &bones {
        let (pa, pb) = (on_floor(positions[a]), on_floor(positions[b]));
        if let (Some(sa), Some(sb)) = (proj.project(pa), proj.project(pb)) {
            let w = 2.0 * LIMB_RADIUS_M * proj.points_per_metre((pa + pb) * 0.5);
            painter.line_segment([pos(sa), pos(sb)], Stroke::new(w.max(1.0), shadow));
        }
    }
    bones.sort_by(|x, y| y.0.total_cmp(&x.0));
    for &(_, a, b) in &bones {
        let (Some(sa), Some(sb)) = (proj.project(positions[a]), proj.project(positions[b])) else {
            continue;
        };
        let r = (LIMB_RADIUS_M * proj.points_per_metre((positions[a] + positions[b]) * 0.5))
            .clamp(1.5, 40.0);
        let tint = TINTS[usize::from(sides.get(b).copied().unwrap_or(0)).min(2)];
        let rim = tint.gamma_multiply(0.45);
        let core = tint.lerp_to_gamma(theme::LIMB_HIGHLIGHT, 0.35);
        for (p, w, c) in [
            (sa, r + 1.0, rim),
            (sb, r + 1.0, rim),
            (sa, r, tint),
            (sb, r, tint),
        ] {
            painter.circle_filled(pos(p), w, c);
        }
        painter.line_segment([pos(sa), pos(sb)], Stroke::new(2.0 * r + 2.0, rim));
        painter.line_segment([pos(sa), pos(sb)], Stroke::new(2.0 * r, tint));
        // A highlight a little up the screen from the bone's axis reads as shading.
        let lift = egui::vec2(0.0, -0.35 * r);
        painter.line_segment([pos(sa) + lift, pos(sb) + lift], Stroke::new(0.6 * r, core));
    }
}

#[cfg(test)]
mod tests {
    use ringside_core::{JointRole, RoleTable};

    /// Joints under the left shoulder or hip are left, under the right ones right, the
    /// trunk neither.
    #[test]
    fn limbs_take_the_side_of_their_shoulder_or_hip() {
        // 0 hips, 1 spine, 2 l shoulder, 3 l elbow, 4 r shoulder, 5 r elbow, 6 l hip, 7 r hip.
        let parents = [
            None,
            Some(0),
            Some(1),
            Some(2),
            Some(1),
            Some(4),
            Some(0),
            Some(0),
        ];
        let roles = RoleTable::from_pairs(
            "test",
            [
                (JointRole::Hips, 0),
                (JointRole::LeftShoulder, 2),
                (JointRole::RightShoulder, 4),
                (JointRole::LeftUpperLeg, 6),
                (JointRole::RightUpperLeg, 7),
            ],
        );
        assert_eq!(roles.limb_sides(&parents), [0, 0, 1, 1, 2, 2, 1, 2]);
    }
}
