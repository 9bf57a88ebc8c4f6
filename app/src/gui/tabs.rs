//! The side panel's tabs behind one trait: each draws itself from what the app lets it
//! see ([`TabContext`]) and hands back a [`TabOutput`], which the app applies in one place.

use std::path::{Path, PathBuf};

use egui::Ui;
use ringside_core::cleanup::CleanupParams;

use super::document::Document;
use super::driving::{DriveJob, DriveSettings, drive_ui};
use super::evaluation::{EvaluationPanel, evaluation_ui};
use super::experts::{ExpertsPanel, experts_ui};
use super::panels;
use super::tab_output::TabOutput;
use super::takes::TakesPanel;
use super::training::{TrainSettings, TrainingPanel, training_ui};

/// What a tab sees of the app while it draws.
pub struct TabContext<'a> {
    /// The open take.
    pub doc: Option<&'a Document>,
    /// The model Stats, Drive and Evaluate use.
    pub model: Option<&'a PathBuf>,
    /// The playhead's frame.
    pub playhead: usize,
    /// The cleanup the take asks for (the one shown while it is computed).
    pub asked_cleanup: CleanupParams,
    /// A cleanup is being computed.
    pub cleaning: bool,
    /// The folder the Takes tab lists.
    pub folder: Option<&'a Path>,
}

/// A side-panel tab.
pub trait SideTab {
    /// Whether the tab shows nothing but "No take open." without a take.
    fn needs_take(&self) -> bool {
        true
    }

    /// Draws the tab; what it asks the app to do comes back.
    fn ui(&mut self, ui: &mut Ui, cx: &TabContext<'_>) -> TabOutput;
}

/// Annotate: the detection thresholds and the labels they make.
pub struct AnnotateTab;

/// Clean: contacts and foot pinning.
pub struct CleanTab;

/// Stats: the labels' statistics and the experts' activations over the take.
pub struct StatsTab<'a>(pub &'a ExpertsPanel);

/// Takes: the open folder's captures.
pub struct TakesTab<'a>(pub &'a TakesPanel);

/// Train: a run's settings, progress and curves, the sweep launcher, the runs so far.
pub struct TrainTab<'a> {
    /// The run under way and its curves.
    pub panel: &'a mut TrainingPanel,
    /// The settings kept between sessions.
    pub settings: &'a mut TrainSettings,
}

/// Drive: the live controller's settings and state.
pub struct DriveTab<'a> {
    /// The drive under way.
    pub job: Option<&'a DriveJob>,
    /// The settings kept between sessions.
    pub settings: &'a mut DriveSettings,
}

/// Evaluate: the protocols' settings and results.
pub struct EvaluateTab<'a>(pub &'a mut EvaluationPanel);

impl SideTab for AnnotateTab {
    fn ui(&mut self, ui: &mut Ui, cx: &TabContext<'_>) -> TabOutput {
        cx.doc.map_or_else(TabOutput::default, |doc| {
            panels::annotation_ui(ui, doc, cx.asked_cleanup)
        })
    }
}

impl SideTab for CleanTab {
    fn ui(&mut self, ui: &mut Ui, cx: &TabContext<'_>) -> TabOutput {
        cx.doc.map_or_else(TabOutput::default, |doc| {
            panels::cleanup_ui(ui, doc, cx.playhead, cx.asked_cleanup, cx.cleaning)
        })
    }
}

impl SideTab for StatsTab<'_> {
    fn ui(&mut self, ui: &mut Ui, cx: &TabContext<'_>) -> TabOutput {
        cx.doc.map_or_else(TabOutput::default, |doc| {
            panels::stats_ui(ui, doc);
            ui.separator();
            experts_ui(ui, self.0, cx.model, doc)
        })
    }
}

impl SideTab for TakesTab<'_> {
    fn needs_take(&self) -> bool {
        false
    }

    fn ui(&mut self, ui: &mut Ui, cx: &TabContext<'_>) -> TabOutput {
        self.0.ui(ui, cx.folder, cx.doc.map(|d| d.path.as_path()))
    }
}

impl SideTab for TrainTab<'_> {
    fn needs_take(&self) -> bool {
        false
    }

    fn ui(&mut self, ui: &mut Ui, cx: &TabContext<'_>) -> TabOutput {
        training_ui(ui, self.panel, self.settings, cx.doc)
    }
}

impl SideTab for DriveTab<'_> {
    fn needs_take(&self) -> bool {
        false
    }

    fn ui(&mut self, ui: &mut Ui, cx: &TabContext<'_>) -> TabOutput {
        drive_ui(ui, self.job, self.settings, cx.doc)
    }
}

impl SideTab for EvaluateTab<'_> {
    fn needs_take(&self) -> bool {
        false
    }

    fn ui(&mut self, ui: &mut Ui, cx: &TabContext<'_>) -> TabOutput {
        evaluation_ui(ui, self.0, cx.model, cx.doc)
    }
}
