//! What every side-panel tab hands back to the app each frame, in one type: commands for
//! the open take, a message for the status line, a file dialog to open. The app applies it
//! in one place (`side_panel`), so no tab edits the document or the window directly.

use super::document::Command;
use super::file_browser::Browse;

/// One frame's output of a tab.
#[derive(Debug, Default)]
pub struct TabOutput {
    /// Commands for the open take, in order.
    pub commands: Vec<Command>,
    /// A message for the status line and the log.
    pub message: Option<String>,
    /// A file dialog to open.
    pub browse: Option<Browse>,
}

impl TabOutput {
    /// Only commands.
    #[must_use]
    pub fn commands(commands: Vec<Command>) -> Self {
        Self {
            commands,
            ..Self::default()
        }
    }

    /// Only a message, if any.
    #[must_use]
    pub fn message(message: Option<String>) -> Self {
        Self {
            message,
            ..Self::default()
        }
    }

    /// This output followed by `other` (its commands after these; its message and dialog
    /// where it has one).
    #[must_use]
    pub fn and(mut self, other: Self) -> Self {
        self.commands.extend(other.commands);
        self.message = other.message.or(self.message);
        self.browse = other.browse.or(self.browse);
        self
    }
}
