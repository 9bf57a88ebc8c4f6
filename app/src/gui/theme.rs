//! Every colour the workstation paints, named by what it shows: the left and right sides,
//! the label tracks, hits and misses, the timeline, the viewport, the loss plots, the log.
//! egui's own visuals (panels, widgets, text) come from its dark theme.

use egui::Color32;

/// The left hand or side: punches, targets, plots.
pub const LEFT: Color32 = Color32::from_rgb(70, 160, 230);
/// The right hand or side.
pub const RIGHT: Color32 = Color32::from_rgb(230, 80, 100);
/// The left foot's steps.
pub const LEFT_STEP: Color32 = Color32::from_rgb(90, 200, 140);
/// The right foot's steps.
pub const RIGHT_STEP: Color32 = Color32::from_rgb(220, 170, 70);
/// A contact span on the timeline.
pub const CONTACT_SPAN: Color32 = Color32::from_rgb(80, 170, 110);
/// A planted foot in the viewport.
pub const PLANTED_FOOT: Color32 = Color32::from_rgb(80, 220, 120);
/// A target hit (within the threshold).
pub const HIT: Color32 = Color32::from_rgb(90, 200, 120);
/// A target missed.
pub const MISS: Color32 = Color32::from_rgb(230, 80, 80);
/// The playhead.
pub const PLAYHEAD: Color32 = Color32::from_rgb(255, 220, 80);
/// The selected label's outline and apex.
pub const SELECTION: Color32 = Color32::YELLOW;
/// A label's edge and an auto label's outline.
pub const LABEL_EDGE: Color32 = Color32::WHITE;

/// The timeline's background.
pub const TIMELINE_BACKGROUND: Color32 = Color32::from_gray(30);
/// The expert strip's background.
pub const STRIP_BACKGROUND: Color32 = Color32::from_gray(22);
/// A tick of the frame ruler.
pub const TICK: Color32 = Color32::from_gray(80);
/// A tick's frame number.
pub const TICK_TEXT: Color32 = Color32::from_gray(160);
/// A row's name on the timeline.
pub const ROW_NAME: Color32 = Color32::from_gray(190);

/// The viewport's background.
pub const VIEWPORT_BACKGROUND: Color32 = Color32::from_gray(24);
/// The floor grid.
pub const FLOOR_GRID: Color32 = Color32::from_gray(55);
/// The untouched capture drawn as a ghost under the cleaned one.
pub const GHOST: Color32 = Color32::from_rgba_unmultiplied_const(160, 160, 160, 90);
/// The trajectory window's past samples.
pub const TRAJECTORY_PAST: Color32 = Color32::from_rgb(120, 160, 255);
/// The trajectory window's future samples.
pub const TRAJECTORY_FUTURE: Color32 = Color32::from_rgb(255, 140, 90);
/// Left and right punch targets in the viewport.
pub const PUNCH_TARGETS: [Color32; 2] = [
    Color32::from_rgb(90, 200, 255),
    Color32::from_rgb(255, 90, 120),
];
/// The character-local frame's origin and facing.
pub const LOCAL_FRAME: Color32 = Color32::from_rgb(255, 200, 60);
/// The body's tints: trunk and head, left limbs, right limbs.
pub const BODY_TINTS: [Color32; 3] = [
    Color32::from_rgb(215, 215, 222),
    Color32::from_rgb(100, 170, 245),
    Color32::from_rgb(245, 125, 110),
];
/// What a limb's core is lightened towards (35 % of the way), over its tint.
pub const LIMB_HIGHLIGHT: Color32 = Color32::WHITE;
/// The body's shadow on the floor.
pub const SHADOW: Color32 = Color32::from_rgba_unmultiplied_const(0, 0, 0, 90);

/// Training loss of a single run, wherever it is drawn.
pub const TRAIN_LOSS: Color32 = Color32::from_rgb(70, 160, 230);
/// Validation loss of a single run, wherever it is drawn.
pub const VALIDATION_LOSS: Color32 = Color32::from_rgb(240, 150, 40);
/// One colour per run when several runs share a plot.
pub const RUNS: [Color32; 6] = [
    Color32::from_rgb(240, 150, 40),
    Color32::from_rgb(70, 160, 230),
    Color32::from_rgb(110, 200, 90),
    Color32::from_rgb(220, 90, 200),
    Color32::from_rgb(230, 80, 100),
    Color32::from_rgb(200, 200, 80),
];

/// An error in the log window.
pub const LOG_ERROR: Color32 = Color32::from_rgb(235, 90, 90);
/// A warning in the log window.
pub const LOG_WARNING: Color32 = Color32::from_rgb(230, 180, 60);
