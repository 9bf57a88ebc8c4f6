//! The label set and its edits: every edit is a command that yields its own inverse, so
//! any sequence can be undone and redone exactly. Editing an auto label makes it manual.

use serde::{Deserialize, Serialize};

use super::label::{Label, Origin, Track, interval_iou};
use crate::annotate::vocabulary::PunchKind;

/// Why an edit was refused; the label set is unchanged.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum EditError {
    /// The edit names a label the set does not hold.
    #[error("no label with id {0}")]
    NoLabel(u64),
    /// A range that ends before it starts, or an apex outside it.
    #[error("{what} {value} must lie in {start}..={end}")]
    OutOfRange {
        /// Which frame (`end`, `apex`, `split frame`).
        what: &'static str,
        /// The frame given.
        value: usize,
        /// First allowed frame.
        start: usize,
        /// Last allowed frame.
        end: usize,
    },
    /// A range whose start is after its end.
    #[error("start {start} is after end {end}")]
    Reversed {
        /// First frame given.
        start: usize,
        /// Last frame given.
        end: usize,
    },
    /// A punch target with a non-finite coordinate.
    #[error("a punch target must be finite")]
    NonFiniteTarget,
    /// A punch label moved to a step track or the other way.
    #[error("a {from:?} label cannot move to the {to:?} track")]
    TrackKind {
        /// The label's track.
        from: Track,
        /// The track asked for.
        to: Track,
    },
    /// A merge of one label with itself or of labels of different tracks.
    #[error("only two different labels of one track can merge")]
    Merge,
    /// The edit would make a label overlap a manual one on its track.
    #[error(
        "frames {start}..={end} would overlap label {other} ({other_start}..={other_end}) on the {track:?} track"
    )]
    Overlap {
        /// The track.
        track: Track,
        /// First frame of the edited label.
        start: usize,
        /// Last frame of the edited label.
        end: usize,
        /// The label it would overlap.
        other: u64,
        /// That label's first frame.
        other_start: usize,
        /// That label's last frame.
        other_end: usize,
    },
}

/// An edit a user (or re-annotation) makes.
#[derive(Clone, Debug, PartialEq)]
pub enum Edit {
    /// Add a label (its id is assigned).
    Add(Label),
    /// Delete a label.
    Delete(u64),
    /// Move the start and end frames.
    SetRange {
        /// Label.
        id: u64,
        /// New first frame.
        start: usize,
        /// New last frame.
        end: usize,
    },
    /// Move the apex.
    SetApex {
        /// Label.
        id: u64,
        /// New apex frame.
        apex: usize,
    },
    /// Set the punch target.
    SetTarget {
        /// Label.
        id: u64,
        /// Local target.
        local: [f32; 3],
        /// World target.
        world: [f32; 3],
    },
    /// Set the punch kind.
    SetPunchKind {
        /// Label.
        id: u64,
        /// Kind, or none.
        kind: Option<PunchKind>,
    },
    /// Move a label to another track (change hand or foot).
    SetTrack {
        /// Label.
        id: u64,
        /// New track.
        track: Track,
    },
    /// Split a label in two at `at` (the second part starts there).
    Split {
        /// Label.
        id: u64,
        /// First frame of the second part.
        at: usize,
    },
    /// Merge two labels of one track into the first.
    Merge {
        /// Kept label.
        first: u64,
        /// Absorbed label.
        second: u64,
    },
    /// Replace every auto label with these (re-annotation); manual labels stay, and new
    /// auto labels that overlap a manual one on its track are dropped. A new auto label
    /// that covers an old one of its track (interval `IoU` at least 0.5) keeps its id, so a
    /// selection survives a threshold change.
    ReplaceAuto(Vec<Label>),
    /// Replace every label: `manual` as given (a trim moved them to new frame numbers),
    /// then `auto` as [`Edit::ReplaceAuto`] would add them.
    Rebase {
        /// The manual labels, ids kept.
        manual: Vec<Label>,
        /// Fresh auto labels.
        auto: Vec<Label>,
    },
}

/// A change of the label set: labels removed (by id) and labels inserted.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Patch {
    /// Labels before the change (removed by it).
    pub removed: Vec<Label>,
    /// Labels after the change (inserted by it).
    pub inserted: Vec<Label>,
}

impl Patch {
    /// The patch that undoes this one.
    #[must_use]
    pub fn inverse(&self) -> Self {
        Self {
            removed: self.inserted.clone(),
            inserted: self.removed.clone(),
        }
    }
}

/// The labels of a take, kept sorted by (track, start, id), with undo and redo.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct LabelSet {
    labels: Vec<Label>,
    next_id: u64,
    #[serde(skip)]
    undo: Vec<Patch>,
    #[serde(skip)]
    redo: Vec<Patch>,
    #[serde(skip)]
    last_was_reannotation: bool,
}

impl LabelSet {
    /// A set holding `labels` (ids are renumbered where 0 or repeated).
    #[must_use]
    pub fn from_labels(labels: Vec<Label>) -> Self {
        let mut set = Self::default();
        let mut seen = std::collections::HashSet::new();
        for l in &labels {
            set.next_id = set.next_id.max(l.id + 1);
        }
        for mut l in labels {
            if l.id == 0 || !seen.insert(l.id) {
                set.next_id += 1;
                l.id = set.next_id;
                seen.insert(l.id);
            }
            set.labels.push(l);
        }
        set.next_id += 1;
        set.sort();
        set
    }

    fn sort(&mut self) {
        self.labels.sort_by_key(|l| (l.track, l.start, l.id));
    }

    /// All labels, sorted by track then start.
    #[must_use]
    pub fn labels(&self) -> &[Label] {
        &self.labels
    }

    /// One label by id.
    #[must_use]
    pub fn get(&self, id: u64) -> Option<&Label> {
        self.labels.iter().find(|l| l.id == id)
    }

    /// Labels of one track, in start order.
    pub fn track(&self, track: Track) -> impl Iterator<Item = &Label> {
        self.labels.iter().filter(move |l| l.track == track)
    }

    /// True when there is something to undo.
    #[must_use]
    pub fn can_undo(&self) -> bool {
        !self.undo.is_empty()
    }

    /// True when there is something to redo.
    #[must_use]
    pub fn can_redo(&self) -> bool {
        !self.redo.is_empty()
    }

    /// Drops the undo and redo history (the labels stay): a take's first annotation is
    /// where its history starts, not a step to undo.
    pub fn forget_history(&mut self) {
        self.undo.clear();
        self.redo.clear();
        self.last_was_reannotation = false;
    }

    /// Steps on the undo stack (a re-annotation merged into the one before adds none).
    #[must_use]
    pub fn undo_depth(&self) -> usize {
        self.undo.len()
    }

    fn fresh_id(&mut self) -> u64 {
        let id = self.next_id.max(1);
        self.next_id = id + 1;
        id
    }

    fn find(&self, id: u64) -> Result<&Label, EditError> {
        self.get(id).ok_or(EditError::NoLabel(id))
    }

    /// Applies an edit and records it for undo; returns the id of the label it created or
    /// changed (for selection), if one. A hand edit never makes two labels of a track
    /// overlap: the auto labels it would overlap go in the same step (the hand wins, as in
    /// re-annotation), and an edit that would overlap a manual label is refused
    /// ([`EditError::Overlap`]).
    pub fn apply(&mut self, edit: Edit) -> Result<Option<u64>, EditError> {
        self.apply_described(edit, &|_| {})
    }

    /// [`Self::apply`], with `describe` filling what the motion says about each label the
    /// edit moves (new frames, apex or hand: split, merge, range, apex, track) or adds bare
    /// (a punch without a target, a step without a direction), before it is recorded: the
    /// workstation passes the detector's own description (`detect::describe_label`), so a
    /// hand-made or moved punch has its target, kind and speed like an automatic one.
    pub fn apply_described(
        &mut self,
        edit: Edit,
        describe: &dyn Fn(&mut Label),
    ) -> Result<Option<u64>, EditError> {
        let checked = !matches!(edit, Edit::ReplaceAuto(_) | Edit::Rebase { .. });
        let moves = matches!(
            edit,
            Edit::SetRange { .. }
                | Edit::SetApex { .. }
                | Edit::SetTrack { .. }
                | Edit::Split { .. }
                | Edit::Merge { .. }
        );
        let adds = matches!(edit, Edit::Add(_));
        let next_id = self.next_id;
        let (mut patch, focus) = self.patch_for(edit)?;
        for label in &mut patch.inserted {
            let bare = if label.track.is_punch() {
                label.target_world.is_none()
            } else {
                label.step_direction.is_none()
            };
            if moves || (adds && bare) {
                describe(label);
            }
        }
        if checked {
            match self.overlapped(&patch) {
                Ok(autos) => patch.removed.extend(autos),
                Err(e) => {
                    self.next_id = next_id;
                    return Err(e);
                }
            }
        }
        self.apply_patch(&patch);
        self.undo.push(patch);
        self.redo.clear();
        self.last_was_reannotation = false;
        Ok(focus)
    }

    /// Applies a re-annotation; when the previous undo step was also a re-annotation made
    /// this way, the two become one step (a slider dragged over many values undoes at once).
    pub fn apply_merging_reannotation(&mut self, auto: Vec<Label>) -> Result<(), EditError> {
        if self.last_was_reannotation
            && self.undo.last().is_some()
            && let Some(previous) = self.undo.pop()
        {
            self.apply_patch(&previous.inverse());
        }
        self.apply(Edit::ReplaceAuto(auto))?;
        self.last_was_reannotation = true;
        Ok(())
    }

    /// Ends a run of merging re-annotations: the next one is a step of its own (a slider
    /// released, then another dragged, undo one at a time).
    pub fn end_merging(&mut self) {
        self.last_was_reannotation = false;
    }

    /// Undoes the last edit; false when there is none.
    pub fn undo(&mut self) -> bool {
        let Some(patch) = self.undo.pop() else {
            return false;
        };
        self.apply_patch(&patch.inverse());
        self.redo.push(patch);
        // The step now on top is not the re-annotation just undone: the next one must not
        // fold into it (it would undo a hand correction and drop it).
        self.last_was_reannotation = false;
        true
    }

    /// Redoes the last undone edit; false when there is none.
    pub fn redo(&mut self) -> bool {
        let Some(patch) = self.redo.pop() else {
            return false;
        };
        self.apply_patch(&patch);
        self.undo.push(patch);
        self.last_was_reannotation = false;
        true
    }

    /// The auto labels a patch's inserted labels would overlap on their tracks among those
    /// it leaves in place, or the first manual label they would (overlaps already in the
    /// set, say from an older take file, are not counted).
    fn overlapped(&self, patch: &Patch) -> Result<Vec<Label>, EditError> {
        let removed: std::collections::HashSet<u64> = patch.removed.iter().map(|l| l.id).collect();
        let mut autos: Vec<Label> = Vec::new();
        for new in &patch.inserted {
            let others = self.labels.iter().filter(|o| !removed.contains(&o.id));
            for o in others.chain(&patch.inserted) {
                if o.id == new.id || o.track != new.track || o.start > new.end || new.start > o.end
                {
                    continue;
                }
                let kept = patch.inserted.iter().any(|i| i.id == o.id);
                if o.origin.is_kept() || kept {
                    return Err(EditError::Overlap {
                        track: new.track,
                        start: new.start,
                        end: new.end,
                        other: o.id,
                        other_start: o.start,
                        other_end: o.end,
                    });
                }
                if !autos.iter().any(|a| a.id == o.id) {
                    autos.push(o.clone());
                }
            }
        }
        Ok(autos)
    }

    /// The free frames on `track` around `frame` (which no label of the track covers):
    /// from just after the label before to just before the label after, within
    /// `0..frames`; `None` when a label covers `frame`.
    #[must_use]
    pub fn gap_at(&self, track: Track, frame: usize, frames: usize) -> Option<(usize, usize)> {
        let mut first = 0;
        let mut last = frames.saturating_sub(1);
        for l in self.track(track) {
            if l.start <= frame && frame <= l.end {
                return None;
            }
            if l.end < frame {
                first = first.max(l.end + 1);
            } else if l.start > frame {
                last = last.min(l.start - 1);
            }
        }
        (first <= last).then_some((first, last))
    }

    fn apply_patch(&mut self, patch: &Patch) {
        let removed: std::collections::HashSet<u64> = patch.removed.iter().map(|l| l.id).collect();
        self.labels.retain(|l| !removed.contains(&l.id));
        self.labels.extend(patch.inserted.iter().cloned());
        for l in &patch.inserted {
            self.next_id = self.next_id.max(l.id + 1);
        }
        self.sort();
    }

    /// A corrected label: manual, full confidence.
    fn corrected(label: &Label) -> Label {
        Label {
            origin: Origin::Manual,
            confidence: 1.0,
            ..label.clone()
        }
    }

    fn patch_for(&mut self, edit: Edit) -> Result<(Patch, Option<u64>), EditError> {
        match edit {
            Edit::Add(mut label) => {
                check_range(label.start, label.end, label.apex)?;
                label.id = self.fresh_id();
                let id = label.id;
                Ok((
                    Patch {
                        removed: vec![],
                        inserted: vec![label],
                    },
                    Some(id),
                ))
            }
            Edit::Delete(id) => Ok((
                Patch {
                    removed: vec![self.find(id)?.clone()],
                    inserted: vec![],
                },
                None,
            )),
            Edit::SetRange { id, start, end } => self.correct(id, |old, corrected| {
                let apex = old.apex.clamp(start.min(end), end.max(start));
                check_range(start, end, apex)?;
                Ok(Label {
                    start,
                    end,
                    apex,
                    ..corrected
                })
            }),
            Edit::SetApex { id, apex } => self.correct(id, |old, corrected| {
                check_range(old.start, old.end, apex)?;
                Ok(Label { apex, ..corrected })
            }),
            Edit::SetTarget { id, local, world } => self.correct(id, |_, corrected| {
                if !local.iter().chain(&world).all(|v| v.is_finite()) {
                    return Err(EditError::NonFiniteTarget);
                }
                Ok(Label {
                    target_local: Some(local),
                    target_world: Some(world),
                    ..corrected
                })
            }),
            Edit::SetPunchKind { id, kind } => self.correct(id, |_, corrected| {
                Ok(Label {
                    punch_kind: kind,
                    ..corrected
                })
            }),
            Edit::SetTrack { id, track } => self.correct(id, |old, corrected| {
                if old.track.is_punch() != track.is_punch() {
                    return Err(EditError::TrackKind {
                        from: old.track,
                        to: track,
                    });
                }
                Ok(Label { track, ..corrected })
            }),
            Edit::Split { id, at } => self.split(id, at),
            Edit::Merge { first, second } => self.merge(first, second),
            Edit::ReplaceAuto(new) => {
                let removed: Vec<Label> = self
                    .labels
                    .iter()
                    .filter(|l| l.origin == Origin::Auto)
                    .cloned()
                    .collect();
                let manual: Vec<Label> = self
                    .labels
                    .iter()
                    .filter(|l| l.origin.is_kept())
                    .cloned()
                    .collect();
                let inserted = self.fresh_auto(new, &manual, &removed);
                Ok((Patch { removed, inserted }, None))
            }
            Edit::Rebase { manual, auto } => self.rebase(manual, auto),
        }
    }

    /// The patch replacing label `id` with what `change` makes of it (given the label and
    /// its corrected copy).
    fn correct(
        &self,
        id: u64,
        change: impl FnOnce(&Label, Label) -> Result<Label, EditError>,
    ) -> Result<(Patch, Option<u64>), EditError> {
        let old = self.find(id)?;
        let new = change(old, Self::corrected(old))?;
        Ok((
            Patch {
                removed: vec![old.clone()],
                inserted: vec![new],
            },
            Some(id),
        ))
    }

    /// Label `id` cut in two before frame `at`; the second part gets a fresh id.
    fn split(&mut self, id: u64, at: usize) -> Result<(Patch, Option<u64>), EditError> {
        let old = self.find(id)?.clone();
        if at <= old.start || at > old.end {
            return Err(EditError::OutOfRange {
                what: "split frame",
                value: at,
                start: old.start + 1,
                end: old.end,
            });
        }
        let first = Label {
            end: at - 1,
            apex: old.apex.min(at - 1),
            ..Self::corrected(&old)
        };
        let second = Label {
            id: self.fresh_id(),
            start: at,
            apex: old.apex.max(at),
            ..Self::corrected(&old)
        };
        Ok((
            Patch {
                removed: vec![old],
                inserted: vec![first, second],
            },
            Some(id),
        ))
    }

    /// Two labels of one track as one, spanning both, with the first's id and fields.
    fn merge(&self, first: u64, second: u64) -> Result<(Patch, Option<u64>), EditError> {
        let a = self.find(first)?.clone();
        let b = self.find(second)?.clone();
        if a.track != b.track || first == second {
            return Err(EditError::Merge);
        }
        let merged = Label {
            start: a.start.min(b.start),
            end: a.end.max(b.end),
            ..Self::corrected(&a)
        };
        Ok((
            Patch {
                removed: vec![a, b],
                inserted: vec![merged],
            },
            Some(first),
        ))
    }

    /// Every label replaced by `manual` (checked; missing or repeated ids made fresh) and
    /// `auto` beside them.
    fn rebase(
        &mut self,
        manual: Vec<Label>,
        auto: Vec<Label>,
    ) -> Result<(Patch, Option<u64>), EditError> {
        let removed = self.labels.clone();
        let mut seen = std::collections::HashSet::new();
        let mut kept = Vec::new();
        for mut l in manual {
            check_range(l.start, l.end, l.apex)?;
            if l.id == 0 || !seen.insert(l.id) {
                l.id = self.fresh_id();
                seen.insert(l.id);
            }
            self.next_id = self.next_id.max(l.id + 1);
            kept.push(l);
        }
        let mut inserted = self.fresh_auto(auto, &kept, &[]);
        inserted.extend(kept);
        Ok((Patch { removed, inserted }, None))
    }

    /// New auto labels beside `manual` (those overlapping a manual label on its track
    /// dropped), each with the id of the `old` auto label it covers, else a fresh one.
    fn fresh_auto(&mut self, new: Vec<Label>, manual: &[Label], old: &[Label]) -> Vec<Label> {
        let mut reused = std::collections::HashSet::new();
        let mut inserted = Vec::new();
        // The old labels of each track by start, with the track's longest label: a new
        // label is compared only with the old ones that can overlap it (a 10-minute take's
        // 800 labels against each other took 3 ms a slider move).
        let mut tracks: std::collections::HashMap<Track, (Vec<usize>, usize)> =
            std::collections::HashMap::new();
        for (i, o) in old.iter().enumerate() {
            let t = tracks.entry(o.track).or_default();
            t.0.push(i);
            t.1 = t.1.max(o.end.saturating_sub(o.start));
        }
        for (idx, _) in tracks.values_mut() {
            idx.sort_by_key(|&i| old[i].start);
        }
        for mut label in new {
            let overlaps_manual = manual
                .iter()
                .any(|m| m.track == label.track && m.start <= label.end && label.start <= m.end);
            if overlaps_manual {
                continue;
            }
            label.origin = Origin::Auto;
            let before = tracks.get(&label.track).and_then(|(idx, longest)| {
                let hi = idx.partition_point(|&i| old[i].start <= label.end);
                let from = label.start.saturating_sub(*longest);
                let lo = idx.partition_point(|&i| old[i].start < from);
                // In the old labels' order, as a scan of all of them would meet them.
                let mut near: Vec<usize> = idx[lo..hi.max(lo)]
                    .iter()
                    .copied()
                    .filter(|&i| !reused.contains(&old[i].id))
                    .collect();
                near.sort_unstable();
                near.into_iter()
                    .map(|i| {
                        let o = &old[i];
                        (
                            o.id,
                            interval_iou((o.start, o.end), (label.start, label.end)),
                        )
                    })
                    .filter(|&(_, iou)| iou >= 0.5)
                    .max_by(|a, b| a.1.total_cmp(&b.1))
            });
            label.id = match before {
                Some((id, _)) => {
                    reused.insert(id);
                    id
                }
                None => self.fresh_id(),
            };
            inserted.push(label);
        }
        inserted
    }
}

fn check_range(start: usize, end: usize, apex: usize) -> Result<(), EditError> {
    if start > end {
        return Err(EditError::Reversed { start, end });
    }
    if apex < start || apex > end {
        return Err(EditError::OutOfRange {
            what: "apex",
            value: apex,
            start,
            end,
        });
    }
    Ok(())
}
