//! One open take: the source capture, its take file (cleanup and annotation parameters),
//! the labels with undo, and caches for drawing. Every change goes through
//! [`Document::apply`], the one place that edits the document and records history.
//! Cleanup results are cached by their parameters; [`Document::cleanup_needed`] says which
//! one a command would compute, so the workstation can compute it off the UI thread first
//! and hand it in with [`Document::offer_cleanup`].

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::SystemTime;

use glam::Vec3;
use ringside_core::annotate::{
    AnnotationInput, AnnotationParams, Edit, Label, LabelSet, describe_label, detect_all,
    reannotate,
};
use ringside_core::cleanup::contacts::{
    Agreement, ContactTrack, Span, agreement_with_xsens, detect_contacts, spans_of,
};
use ringside_core::cleanup::{CleanupParams, CleanupResult, clean};
use ringside_core::io::take::{
    Fingerprint, TakeFile, join_labels, load_take, open_take, save_take, split_labels, take_path,
};
use ringside_core::kinematics::fk::world_positions;
use ringside_core::{Capture, Clip, LoadOptions};

/// What the UI asks the document to do.
#[derive(Clone, Debug, PartialEq)]
pub enum Command {
    /// A label edit (undoable).
    Edit(Edit),
    /// Undo the last label edit.
    Undo,
    /// Redo the last undone edit.
    Redo,
    /// New annotation thresholds: re-annotate, keeping manual labels.
    SetAnnotation(AnnotationParams),
    /// New cleanup parameters: clean again, then re-annotate.
    SetCleanup(CleanupParams),
    /// Apply or revert cleanup.
    SetCleanupEnabled(bool),
    /// A gesture (a slider drag, a click, a key press) is over: the next threshold or
    /// cleanup change starts a new undo step instead of folding into this one.
    EndGesture,
}

/// An open take.
pub struct Document {
    /// The capture file.
    pub path: PathBuf,
    /// The source capture (never modified; shared with the cleanup worker).
    pub capture: Arc<Capture>,
    /// The capture's fingerprint now.
    pub fingerprint: Fingerprint,
    /// Parameters as saved in the take file (labels live in `labels`).
    pub take: TakeFile,
    /// Labels inside the shown clip, in its frames, with undo history.
    pub labels: LabelSet,
    /// Labels outside the shown clip (a trim leaves them out), in source-capture frames:
    /// kept and saved, shown again when the trim takes them back in.
    pub hidden: Vec<Label>,
    /// Cleanup of the source with `take.cleanup`, and the source's own contacts.
    pub cleaned: Arc<Cleaned>,
    /// Recently computed cleanups by their parameters, newest last (undo and redo of a
    /// cleanup change find theirs here).
    cleanups: Vec<(CleanupParams, Arc<Cleaned>)>,
    /// Timeline strips: contact spans of the shown clip per effector, then Xsens' own.
    pub contact_strips: Vec<(String, Vec<Span>)>,
    /// Agreement of our contacts on the untouched source with Xsens' own (MVNX only).
    pub xsens_agreement: Vec<(String, Agreement)>,
    /// Annotation signals of the current clip.
    pub input: AnnotationInput,
    /// World positions of the source, frame-major (drawing cache).
    pub source_positions: Vec<Vec3>,
    /// Unsaved changes: the take file as it would be saved differs from the one last saved
    /// or loaded (undoing back to it clears the mark).
    pub dirty: bool,
    /// The take file as last saved or loaded, revision left out ([`Self::content`]).
    saved: TakeFile,
    /// Messages for the user (fingerprint mismatch, recovery).
    pub notices: Vec<String>,
    /// A recovery file newer than the take file, offered back to the user.
    pub recovery: Option<PathBuf>,
    /// Settings changes on the label set's undo stack: undo and redo restore the settings
    /// with the labels, so the panel and the labels never disagree.
    settings_undo: Vec<SettingsStep>,
    /// Settings changes undone, for redo.
    settings_redo: Vec<SettingsStep>,
    /// Edits made so far (saved as the take file's `revision`; see [`recovery_offer`]).
    pub revision: u64,
}

/// The take's settings an edit can change (thresholds, cleanup, cleanup on or off).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Settings {
    annotation: AnnotationParams,
    cleanup: CleanupParams,
    cleanup_enabled: bool,
}

/// One undo step that changed the settings: the label set's undo depth just after it, the
/// settings before and after, and the hidden labels before and after (a trim moves labels
/// in and out of the shown clip).
#[derive(Clone, Debug, PartialEq)]
struct SettingsStep {
    depth: usize,
    before: Settings,
    after: Settings,
    hidden_before: Vec<Label>,
    hidden_after: Vec<Label>,
}

/// The recovery file written while there are unsaved changes.
#[must_use]
pub fn recovery_path(capture: &Path) -> PathBuf {
    let mut p = take_path(capture).into_os_string();
    p.push(".recovery");
    PathBuf::from(p)
}

fn modified(path: &Path) -> Option<SystemTime> {
    std::fs::metadata(path).and_then(|m| m.modified()).ok()
}

/// The recovery file to offer for `capture` whose take file holds `take`: one holding a
/// later revision (or, for files without revisions, a later modification time). A
/// recovery file that cannot be read is not offered; a notice says why.
fn recovery_offer(capture: &Path, take: &TakeFile, notices: &mut Vec<String>) -> Option<PathBuf> {
    let recovery = recovery_path(capture);
    if !recovery.exists() {
        return None;
    }
    match load_take(&recovery) {
        Ok(r) if r.revision > take.revision => Some(recovery),
        Ok(r) if r.revision == 0 && take.revision == 0 => {
            (modified(&recovery) > modified(&take_path(capture))).then_some(recovery)
        }
        Ok(_) => None,
        Err(e) => {
            notices.push(format!("the recovery file is not offered: {e}"));
            None
        }
    }
}

/// How many cleanups [`Document`] keeps (a 10-minute take's is about 25 MB).
const CLEANUPS_KEPT: usize = 4;

/// One cleanup of the source: the cleaned clip with its contacts and figures, the
/// contacts of the untouched source (both kept, so switching cleanup off and on recomputes
/// nothing), and the cleaned clip's world positions for drawing.
pub struct Cleaned {
    /// The cleanup's clip, contacts and before/after figures.
    pub result: CleanupResult,
    /// Contacts of the untouched source (shown and annotated when cleanup is off).
    pub source_contacts: ContactTrack,
    /// World positions of the cleaned clip, frame-major.
    pub positions: Vec<Vec3>,
}

impl Cleaned {
    /// Cleans `capture` with `params` (0.3 s on a 10-minute take: the workstation runs it
    /// on a worker).
    pub fn compute(capture: &Capture, params: &CleanupParams) -> anyhow::Result<Self> {
        let result = clean(&capture.clip, &capture.roles, params)
            .map_err(|e| anyhow::anyhow!("cleanup: {e}"))?;
        let source_contacts = detect_contacts(&capture.clip, &capture.roles, &params.contacts)
            .map_err(|e| anyhow::anyhow!("contacts: {e}"))?;
        let positions = world_positions(&result.clip);
        Ok(Self {
            result,
            source_contacts,
            positions,
        })
    }
}

impl Document {
    /// Loads a capture and its take file (if any) and applies it.
    pub fn load(path: &Path) -> anyhow::Result<Self> {
        let opened = open_take(path, &LoadOptions::default())?;
        let (capture, fingerprint, take, notices) = (
            opened.capture,
            opened.fingerprint,
            opened.take,
            opened.notices,
        );
        let mut notices = notices;
        let recovery = recovery_offer(path, &take, &mut notices);
        let fresh = take.labels.is_empty();
        let mut doc = Self::assemble(
            path.to_owned(),
            capture,
            fingerprint,
            take,
            notices,
            recovery,
        )?;
        if fresh {
            // The first annotation is where the take's history starts: Ctrl+Z right after
            // opening must not empty the tracks.
            doc.reannotate(false)?;
            doc.labels.forget_history();
            doc.saved = doc.content();
        }
        Ok(doc)
    }

    fn assemble(
        path: PathBuf,
        capture: Capture,
        fingerprint: Fingerprint,
        take: TakeFile,
        notices: Vec<String>,
        recovery: Option<PathBuf>,
    ) -> anyhow::Result<Self> {
        let cleaned = Arc::new(Cleaned::compute(&capture, &take.cleanup)?);
        let clip = if take.cleanup_enabled {
            &cleaned.result.clip
        } else {
            &capture.clip
        };
        let input = AnnotationInput::new(clip, &capture.roles, &take.annotation);
        let working = take.working_labels(clip.frame_count());
        let labels = LabelSet::from_labels(working.shown);
        let source_positions = world_positions(&capture.clip);
        let cleanups = vec![(take.cleanup, cleaned.clone())];
        let saved = take.clone();
        let mut doc = Self {
            path,
            capture: Arc::new(capture),
            fingerprint,
            take,
            labels,
            hidden: working.hidden,
            cleaned,
            cleanups,
            contact_strips: Vec::new(),
            xsens_agreement: Vec::new(),
            input,
            source_positions,
            dirty: false,
            saved,
            notices,
            recovery,
            settings_undo: Vec::new(),
            settings_redo: Vec::new(),
            revision: 0,
        };
        doc.revision = doc.take.revision;
        doc.saved = doc.content();
        doc.refresh_strips();
        Ok(doc)
    }

    /// Recomputes the timeline's contact strips (after contacts or cleanup change).
    fn refresh_strips(&mut self) {
        let ours = self.contacts();
        let mut strips: Vec<(String, Vec<Span>)> = ours
            .labels
            .iter()
            .zip(&ours.planted)
            .map(|(l, p)| (l.clone(), spans_of(p)))
            .collect();
        if let Some(x) = &self.capture.xsens_contacts {
            self.xsens_agreement = agreement_with_xsens(&self.cleaned.source_contacts, x);
            let width = x.labels.len();
            for (e, l) in x.labels.iter().enumerate() {
                let flags: Vec<bool> = (0..x.frame_count())
                    .map(|f| x.flags[f * width + e])
                    .collect();
                strips.push((format!("Xsens {l}"), spans_of(&flags)));
            }
        }
        self.contact_strips = strips;
    }

    /// The clip shown and annotated: cleaned when cleanup is on.
    #[must_use]
    pub fn clip(&self) -> &Clip {
        if self.take.cleanup_enabled {
            &self.cleaned.result.clip
        } else {
            &self.capture.clip
        }
    }

    /// Contacts of the shown clip.
    #[must_use]
    pub fn contacts(&self) -> &ContactTrack {
        if self.take.cleanup_enabled {
            &self.cleaned.result.contacts
        } else {
            &self.cleaned.source_contacts
        }
    }

    /// World positions of the shown clip.
    #[must_use]
    pub fn positions(&self) -> &[Vec3] {
        if self.take.cleanup_enabled {
            &self.cleaned.positions
        } else {
            &self.source_positions
        }
    }

    /// Frames of the shown clip.
    #[must_use]
    pub fn frame_count(&self) -> usize {
        self.clip().frame_count()
    }

    /// Re-runs auto-annotation; `merge` folds it into a previous re-annotation's undo step
    /// (a slider being dragged makes one undo step, not hundreds).
    fn reannotate(&mut self, merge: bool) -> anyhow::Result<()> {
        // The fields apart, so the labels can change while the contacts are read.
        let contacts = if self.take.cleanup_enabled {
            &self.cleaned.result.contacts
        } else {
            &self.cleaned.source_contacts
        };
        reannotate(
            &mut self.labels,
            &self.input,
            contacts,
            &self.take.annotation,
            merge,
        )?;
        Ok(())
    }

    /// The cleanup `params` give: from the cache, else computed here (the workstation
    /// computes it on a worker first; see [`Self::cleanup_needed`]).
    fn cleanup_for(&mut self, params: &CleanupParams) -> anyhow::Result<Arc<Cleaned>> {
        if let Some(c) = self.cached_cleanup(params) {
            return Ok(c);
        }
        let c = Arc::new(Cleaned::compute(&self.capture, params)?);
        self.offer_cleanup(*params, c.clone());
        Ok(c)
    }

    fn cached_cleanup(&self, params: &CleanupParams) -> Option<Arc<Cleaned>> {
        self.cleanups
            .iter()
            .find(|(p, _)| p == params)
            .map(|(_, c)| c.clone())
    }

    /// Keeps a cleanup computed elsewhere for the command that needs it.
    pub fn offer_cleanup(&mut self, params: CleanupParams, cleaned: Arc<Cleaned>) {
        self.cleanups.retain(|(p, _)| *p != params);
        self.cleanups.push((params, cleaned));
        if self.cleanups.len() > CLEANUPS_KEPT {
            self.cleanups.remove(0);
        }
    }

    /// The cleanup parameters whose result `command` would have to compute, when it is
    /// not at hand: a new cleanup setting, or the undo or redo of one.
    #[must_use]
    pub fn cleanup_needed(&self, command: &Command) -> Option<CleanupParams> {
        let wanted = match command {
            Command::SetCleanup(p) if p.validate(self.capture.clip.frame_count()).is_ok() => *p,
            Command::Undo => {
                let depth = self.labels.undo_depth();
                self.settings_undo
                    .last()
                    .filter(|s| s.depth == depth && self.labels.can_undo())?
                    .before
                    .cleanup
            }
            Command::Redo => {
                let depth = self.labels.undo_depth() + 1;
                self.settings_redo
                    .last()
                    .filter(|s| s.depth == depth && self.labels.can_redo())?
                    .after
                    .cleanup
            }
            _ => return None,
        };
        (wanted != self.take.cleanup && self.cached_cleanup(&wanted).is_none()).then_some(wanted)
    }

    fn recompute_cleanup(&mut self) -> anyhow::Result<()> {
        let params = self.take.cleanup;
        self.cleaned = self.cleanup_for(&params)?;
        self.input = AnnotationInput::new(self.clip(), &self.capture.roles, &self.take.annotation);
        self.refresh_strips();
        Ok(())
    }

    /// Applies a command; returns the label id to select, if any.
    pub fn apply(&mut self, command: Command) -> anyhow::Result<Option<u64>> {
        let mut focus = None;
        let before = self.settings();
        let hidden_before = self.hidden.clone();
        let depth = self.labels.undo_depth();
        // Labels in source frames as they stand, for a trim that moves the shown window.
        let source_labels =
            join_labels(self.labels.labels(), &self.hidden, self.take.label_offset());
        match command {
            Command::Edit(edit) => {
                let (input, steps) = (&self.input, &self.take.annotation.step);
                focus = self
                    .labels
                    .apply_described(edit, &|l| describe_label(input, steps, l))?;
            }
            Command::EndGesture => {
                self.labels.end_merging();
                return Ok(None);
            }
            Command::Undo => {
                let ids_before: std::collections::HashSet<u64> =
                    self.labels.labels().iter().map(|l| l.id).collect();
                if self.labels.undo()
                    && let Some(step) = self.settings_undo.pop_if(|s| s.depth == depth)
                {
                    self.restore_settings(step.before)?;
                    self.hidden.clone_from(&step.hidden_before);
                    self.settings_redo.push(step);
                }
                self.touched();
                // An undone delete (or any undo that brings back one label) selects it.
                let labels = self.labels.labels();
                let mut back = labels.iter().filter(|l| !ids_before.contains(&l.id));
                return Ok(match (back.next(), back.next()) {
                    (Some(l), None) if labels.len() == ids_before.len() + 1 => Some(l.id),
                    _ => None,
                });
            }
            Command::Redo => {
                let redone = self.labels.redo();
                let depth = self.labels.undo_depth();
                if redone && let Some(step) = self.settings_redo.pop_if(|s| s.depth == depth) {
                    self.restore_settings(step.after)?;
                    self.hidden.clone_from(&step.hidden_after);
                    self.settings_undo.push(step);
                }
                self.touched();
                return Ok(None);
            }
            Command::SetAnnotation(params) => {
                params.validate()?;
                let smoothing_changed = params.facing_smoothing_frames
                    != self.take.annotation.facing_smoothing_frames
                    || params.punch.speed_window_frames
                        != self.take.annotation.punch.speed_window_frames;
                self.take.annotation = params;
                if smoothing_changed {
                    self.input = AnnotationInput::new(
                        self.clip(),
                        &self.capture.roles,
                        &self.take.annotation,
                    );
                }
                self.reannotate(true)?;
            }
            Command::SetCleanup(params) => {
                params.validate(self.capture.clip.frame_count())?;
                let window = self.window();
                self.take.cleanup = params;
                self.recompute_cleanup()?;
                if self.window() == window {
                    self.reannotate(true)?;
                } else {
                    self.rebase(&source_labels)?;
                }
            }
            Command::SetCleanupEnabled(on) => {
                let window = self.window();
                self.take.cleanup_enabled = on;
                self.refresh_strips();
                self.input =
                    AnnotationInput::new(self.clip(), &self.capture.roles, &self.take.annotation);
                if self.window() == window {
                    self.reannotate(false)?;
                } else {
                    self.rebase(&source_labels)?;
                }
            }
        }
        self.record_settings(depth, before, hidden_before);
        self.touched();
        Ok(focus)
    }

    /// Marks an edit: one revision on, unsaved unless it led back to the saved state.
    fn touched(&mut self) {
        self.revision += 1;
        self.dirty = self.content() != self.saved;
    }

    /// The take file as it would be saved now, without its revision (which counts edits,
    /// so it never comes back to the saved one): what decides whether there are unsaved
    /// changes.
    fn content(&self) -> TakeFile {
        TakeFile {
            revision: 0,
            ..self.take_file()
        }
    }

    /// The shown clip's window on the source: its first source frame and its length.
    fn window(&self) -> (usize, usize) {
        (self.take.label_offset(), self.frame_count())
    }

    /// After the shown window moved (a trim, cleanup on or off): every manual label goes to
    /// its frames in the new window, or to the hidden ones when it falls outside; auto
    /// labels are found afresh on the new clip. One undo step with the settings change.
    fn rebase(&mut self, source_labels: &[Label]) -> anyhow::Result<()> {
        let (offset, frames) = self.window();
        let split = split_labels(source_labels, offset, frames);
        let manual = |labels: Vec<Label>| -> Vec<Label> {
            labels.into_iter().filter(|l| l.origin.is_kept()).collect()
        };
        let auto = detect_all(&self.input, self.contacts(), &self.take.annotation)?;
        self.labels.apply(Edit::Rebase {
            manual: manual(split.shown),
            auto,
        })?;
        self.hidden = manual(split.hidden);
        Ok(())
    }

    /// The settings edits change.
    fn settings(&self) -> Settings {
        Settings {
            annotation: self.take.annotation,
            cleanup: self.take.cleanup,
            cleanup_enabled: self.take.cleanup_enabled,
        }
    }

    /// Files the settings change of the edit just made (label undo depth `depth` before it)
    /// beside its label step: a new step, or, when the label set merged a re-annotation into
    /// the one before, that step's new end.
    fn record_settings(&mut self, depth: usize, before: Settings, hidden_before: Vec<Label>) {
        let after = self.settings();
        let now = self.labels.undo_depth();
        let step = SettingsStep {
            depth: now,
            before,
            after,
            hidden_before,
            hidden_after: self.hidden.clone(),
        };
        if now > depth {
            self.settings_redo.clear();
            if after != before {
                self.settings_undo.push(step);
            }
        } else if let Some(last) = self.settings_undo.last_mut()
            && last.depth == now
        {
            last.after = after;
            last.hidden_after = step.hidden_after;
        } else if after != before {
            // A merge into a step that changed no settings (cannot happen: merges follow
            // settings changes); keep the change undoable on its own rather than lose it.
            self.settings_undo.push(step);
        }
    }

    /// Puts settings back (undo, redo) and recomputes what depends on them; the labels come
    /// from the label set's own history, so nothing is re-annotated.
    fn restore_settings(&mut self, s: Settings) -> anyhow::Result<()> {
        let old = self.settings();
        self.take.annotation = s.annotation;
        self.take.cleanup = s.cleanup;
        self.take.cleanup_enabled = s.cleanup_enabled;
        if old.cleanup == s.cleanup {
            if old.cleanup_enabled != s.cleanup_enabled {
                self.refresh_strips();
            }
            self.input =
                AnnotationInput::new(self.clip(), &self.capture.roles, &self.take.annotation);
        } else {
            self.recompute_cleanup()?;
        }
        Ok(())
    }

    /// The take file as it would be saved now.
    #[must_use]
    pub fn take_file(&self) -> TakeFile {
        TakeFile {
            labels: join_labels(self.labels.labels(), &self.hidden, self.take.label_offset()),
            capture: self.fingerprint.clone(),
            revision: self.revision,
            ..self.take.clone()
        }
    }

    /// Saves the take file atomically and removes the recovery file.
    pub fn save(&mut self) -> anyhow::Result<PathBuf> {
        let path = take_path(&self.path);
        save_take(&path, &self.take_file())?;
        let _ = std::fs::remove_file(recovery_path(&self.path));
        self.saved = self.content();
        self.dirty = false;
        Ok(path)
    }

    /// Writes the recovery file (autosave while there are unsaved changes).
    pub fn autosave(&self) -> anyhow::Result<()> {
        save_take(&recovery_path(&self.path), &self.take_file())?;
        Ok(())
    }

    /// Replaces the labels and parameters with the recovery file's.
    pub fn restore_recovery(&mut self) -> anyhow::Result<()> {
        let Some(path) = self.recovery.take() else {
            return Ok(());
        };
        let take = load_take(&path)?;
        self.settings_undo.clear();
        self.settings_redo.clear();
        self.revision = take.revision;
        self.take = take;
        self.recompute_cleanup()?;
        let working = self.take.working_labels(self.frame_count());
        self.labels = LabelSet::from_labels(working.shown);
        self.hidden = working.hidden;
        self.dirty = self.content() != self.saved;
        Ok(())
    }

    /// Drops the recovery file.
    pub fn discard_recovery(&mut self) {
        if let Some(path) = self.recovery.take() {
            let _ = std::fs::remove_file(path);
        }
    }
}
