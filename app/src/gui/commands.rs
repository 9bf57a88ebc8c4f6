//! The workstation's commands in one table (after rerun's `UICommand`): each command's text,
//! tooltip and keyboard shortcuts, read by both the menus and the key handler, so a shortcut
//! is written once.

use egui::{Key, KeyboardShortcut, Modifiers};

/// A command the menus or the keyboard can give.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum UiCommand {
    /// Open a capture.
    Open,
    /// Open a folder of captures.
    OpenFolder,
    /// Save the take file.
    Save,
    /// Undo the last label edit.
    Undo,
    /// Redo it.
    Redo,
    /// Play or pause.
    PlayPause,
    /// One frame back.
    PreviousFrame,
    /// One frame on.
    NextFrame,
    /// To the previous label's start, selecting it.
    PreviousLabel,
    /// To the next label's start, selecting it.
    NextLabel,
    /// To the first frame.
    FirstFrame,
    /// To the last frame.
    LastFrame,
    /// Delete the selected label.
    DeleteLabel,
    /// Add a label at the playhead.
    AddLabel,
    /// Put the camera back where it started.
    ResetCamera,
    /// Close the window (asking first when there are unsaved changes).
    Quit,
}

const fn key(modifiers: Modifiers, key: Key) -> KeyboardShortcut {
    KeyboardShortcut::new(modifiers, key)
}

const COMMAND_SHIFT: Modifiers = Modifiers::COMMAND.plus(Modifiers::SHIFT);

/// Every shortcut of every command (commands without one are not listed).
const SHORTCUTS: [(UiCommand, &[KeyboardShortcut]); 14] = [
    (UiCommand::Open, &[key(Modifiers::COMMAND, Key::O)]),
    (UiCommand::Save, &[key(Modifiers::COMMAND, Key::S)]),
    (UiCommand::Quit, &[key(Modifiers::COMMAND, Key::Q)]),
    (UiCommand::Undo, &[key(Modifiers::COMMAND, Key::Z)]),
    (
        UiCommand::Redo,
        &[key(COMMAND_SHIFT, Key::Z), key(Modifiers::COMMAND, Key::Y)],
    ),
    (UiCommand::PlayPause, &[key(Modifiers::NONE, Key::Space)]),
    (
        UiCommand::PreviousFrame,
        &[key(Modifiers::NONE, Key::ArrowLeft)],
    ),
    (
        UiCommand::NextFrame,
        &[key(Modifiers::NONE, Key::ArrowRight)],
    ),
    (
        UiCommand::PreviousLabel,
        &[key(Modifiers::SHIFT, Key::ArrowLeft)],
    ),
    (
        UiCommand::NextLabel,
        &[key(Modifiers::SHIFT, Key::ArrowRight)],
    ),
    (UiCommand::FirstFrame, &[key(Modifiers::NONE, Key::Home)]),
    (UiCommand::LastFrame, &[key(Modifiers::NONE, Key::End)]),
    (UiCommand::DeleteLabel, &[key(Modifiers::NONE, Key::Delete)]),
    (UiCommand::AddLabel, &[key(Modifiers::NONE, Key::N)]),
];

impl UiCommand {
    /// Every command, in the order the key handler tries them: shifted and Ctrl+Shift
    /// combinations before the plain ones they contain (egui matches a plain binding when
    /// Shift is held too).
    pub const ALL: [Self; 16] = [
        Self::Redo,
        Self::Undo,
        Self::Save,
        Self::Open,
        Self::OpenFolder,
        Self::PreviousLabel,
        Self::NextLabel,
        Self::PlayPause,
        Self::PreviousFrame,
        Self::NextFrame,
        Self::FirstFrame,
        Self::LastFrame,
        Self::DeleteLabel,
        Self::AddLabel,
        Self::ResetCamera,
        Self::Quit,
    ];

    /// Text in menus and buttons.
    #[must_use]
    pub fn text(self) -> &'static str {
        match self {
            Self::Open => "Open...",
            Self::OpenFolder => "Open folder...",
            Self::Save => "Save take file",
            Self::Undo => "Undo",
            Self::Redo => "Redo",
            Self::PlayPause => "Play / pause",
            Self::PreviousFrame => "Previous frame",
            Self::NextFrame => "Next frame",
            Self::PreviousLabel => "Previous label",
            Self::NextLabel => "Next label",
            Self::FirstFrame => "First frame",
            Self::LastFrame => "Last frame",
            Self::DeleteLabel => "Delete label",
            Self::AddLabel => "Add label",
            Self::ResetCamera => "Reset camera",
            Self::Quit => "Quit",
        }
    }

    /// What it does, for tooltips.
    #[must_use]
    pub fn tooltip(self) -> &'static str {
        match self {
            Self::Open => "Open a BVH, MVNX, glTF or FBX capture",
            Self::OpenFolder => "List a folder's captures in the Takes tab",
            Self::Save => "Write the take file (labels, cleanup) beside the capture, atomically",
            Self::Undo => "Undo the last label edit",
            Self::Redo => "Redo the edit last undone",
            Self::PlayPause => "Play or pause the take",
            Self::PreviousFrame => "One frame back",
            Self::NextFrame => "One frame on",
            Self::PreviousLabel => "Jump to the previous label's start and select it",
            Self::NextLabel => "Jump to the next label's start and select it",
            Self::FirstFrame => "Jump to the first frame",
            Self::LastFrame => "Jump to the last frame",
            Self::DeleteLabel => "Delete the selected label",
            Self::AddLabel => {
                "Add a label at the playhead on the selected label's track (left punch otherwise)"
            }
            Self::ResetCamera => "Put the camera back where it started",
            Self::Quit => "Close Ringside (asks first when the take has unsaved changes)",
        }
    }

    /// Its shortcuts, the first shown in menus.
    #[must_use]
    pub fn shortcuts(self) -> &'static [KeyboardShortcut] {
        SHORTCUTS
            .iter()
            .find(|(c, _)| *c == self)
            .map_or(&[], |(_, s)| *s)
    }

    /// The command whose shortcut was pressed this frame, if any (its key consumed).
    #[must_use]
    pub fn pressed(ctx: &egui::Context) -> Option<Self> {
        ctx.input_mut(|i| {
            Self::ALL
                .into_iter()
                .find(|c| c.shortcuts().iter().any(|s| i.consume_shortcut(s)))
        })
    }

    /// The tooltip with the first shortcut, for buttons outside menus.
    #[must_use]
    pub fn hover_text(self, ctx: &egui::Context) -> String {
        self.shortcuts()
            .first()
            .map_or(self.tooltip().to_owned(), |s| {
                format!("{} ({})", self.tooltip(), ctx.format_shortcut(s))
            })
    }

    /// A menu button for the command (its shortcuts beside the text, its tooltip on
    /// hover); true when clicked.
    pub fn menu_button(self, ui: &mut egui::Ui, enabled: bool) -> bool {
        let mut button = egui::Button::new(self.text());
        if !self.shortcuts().is_empty() {
            let keys: Vec<String> = self
                .shortcuts()
                .iter()
                .map(|s| ui.ctx().format_shortcut(s))
                .collect();
            button = button.shortcut_text(keys.join(", "));
        }
        ui.add_enabled(enabled, button)
            .on_hover_text(self.tooltip())
            .clicked()
    }
}

#[cfg(test)]
mod tests {
    use super::UiCommand;

    /// No two commands share a shortcut, and every shortcut that contains another one's
    /// (Ctrl+Shift+Z contains Ctrl+Z) is tried first.
    #[test]
    fn shortcuts_are_unique_and_the_longer_ones_come_first() {
        let all: Vec<(usize, egui::KeyboardShortcut)> = UiCommand::ALL
            .iter()
            .enumerate()
            .flat_map(|(i, c)| c.shortcuts().iter().map(move |s| (i, *s)))
            .collect();
        assert_eq!(all.len(), 15);
        for (i, a) in &all {
            for (j, b) in &all {
                if i == j {
                    continue;
                }
                assert_ne!(
                    a,
                    b,
                    "{:?} and {:?}",
                    UiCommand::ALL[*i],
                    UiCommand::ALL[*j]
                );
                if a.logical_key == b.logical_key && a.modifiers.contains(b.modifiers) {
                    assert!(
                        i < j,
                        "{:?} must come before {:?}",
                        UiCommand::ALL[*i],
                        UiCommand::ALL[*j]
                    );
                }
            }
        }
    }
}
