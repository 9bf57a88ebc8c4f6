//! What every side-panel tab hands back to the app each frame, in one type: commands for
//! the open take, a start or stop of a worker, a message for the status line, a file dialog
//! to open. The app applies it in one place (`side_panel`, then `actions`), so no tab edits
//! the document or the window, or starts or stops a worker, itself.

use std::path::PathBuf;

use ringside_trainer::train::TrainConfig;

use super::document::Command;
use super::file_browser::Browse;

/// A start or a stop a tab asks for. The app carries it out with the open take, the
/// current model and the playhead.
#[derive(Debug)]
pub enum Action {
    /// Open a capture (loading it on a worker).
    Open(PathBuf),
    /// Train with the Train tab's settings into the model file it shows.
    StartTraining,
    /// Train these runs one after another (the sweep launcher's plan).
    StartSweep(Vec<(TrainConfig, PathBuf)>),
    /// Stop the run after its current step, keeping the model so far, and drop the queue.
    StopTraining,
    /// Drive the current model from the playhead.
    StartDriving,
    /// Stop driving; a recording under way is written first.
    StopDriving,
    /// Keep the driven motion from now on.
    StartRecording,
    /// Write the driven motion kept so far as a take beside the open one.
    StopRecording,
    /// Run the evaluation protocols for the current model from the playhead.
    StartEvaluation,
    /// Stop the evaluation under way.
    StopEvaluation,
    /// Read the Evaluate tab's target file into its targets.
    LoadTargets,
    /// Forget the targets read from a file.
    ClearTargets,
    /// Run the current model's gating network over the open take.
    RunExperts,
}

/// One frame's output of a tab.
#[derive(Debug, Default)]
pub struct TabOutput {
    /// Commands for the open take, in order.
    pub commands: Vec<Command>,
    /// A message for the status line and the log.
    pub message: Option<String>,
    /// A file dialog to open.
    pub browse: Option<Browse>,
    /// A worker to start or stop.
    pub action: Option<Action>,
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
        self.action = other.action.or(self.action);
        self
    }
}
