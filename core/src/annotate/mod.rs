//! Automatic punch and step annotation with tunable thresholds, editable labels with undo,
//! and the per-frame label signals training reads.
//!
//! Flow: [`AnnotationInput::new`] derives the wrist and heel signals once; [`detect_all`]
//! applies [`AnnotationParams`] to them (cheap, so a GUI slider re-runs it live); the result
//! goes into a [`LabelSet`] through [`Edit::ReplaceAuto`], which keeps every manual label.

pub mod detect;
pub mod edit;
pub mod input;
pub mod label;
pub mod params;
pub mod punch_kind;
pub mod signals;
pub mod target_volume;
pub mod vocabulary;

pub use detect::{describe_label, describe_punch, detect_all, detect_punches, detect_steps};
pub use edit::{Edit, EditError, LabelSet, Patch};
pub use input::{AnnotationInput, ArmSignals};
pub use label::{Label, Origin, Track, interval_iou};
pub use params::{AnnotationParams, PunchParams, StepParams};
pub use punch_kind::classify_punch;
pub use signals::{KindCount, LabelStats, PunchSignal, label_stats, punch_signals};
pub use target_volume::{TargetBox, TargetVolume};
pub use vocabulary::{PunchKind, StepDirection};

/// Why re-annotation failed; the label set is unchanged.
#[derive(Debug, thiserror::Error)]
pub enum ReannotateError {
    /// A threshold outside its range.
    #[error(transparent)]
    Params(#[from] crate::ParamError),
    /// The new labels could not be applied.
    #[error(transparent)]
    Edit(#[from] EditError),
}

/// Re-runs detection with `params` and replaces the set's auto labels (manual ones stay),
/// as one undoable edit; with `merge`, it folds into the previous re-annotation's undo step
/// (a slider dragged over many values undoes at once). The one re-annotation path of the
/// command line and the workstation.
pub fn reannotate(
    labels: &mut LabelSet,
    input: &AnnotationInput,
    contacts: &crate::cleanup::contacts::ContactTrack,
    params: &AnnotationParams,
    merge: bool,
) -> Result<(), ReannotateError> {
    let auto = detect_all(input, contacts, params)?;
    if merge {
        labels.apply_merging_reannotation(auto)?;
    } else {
        labels.apply(Edit::ReplaceAuto(auto))?;
    }
    Ok(())
}

/// Contacts and auto labels of a clip in one call (detect contacts, derive the signals,
/// apply the thresholds): what a fresh take gets before anyone edits it.
pub fn auto_annotate(
    clip: &crate::Clip,
    roles: &crate::RoleTable,
    contacts: &crate::cleanup::contacts::ContactParams,
    params: &AnnotationParams,
) -> Result<(crate::cleanup::contacts::ContactTrack, Vec<Label>), crate::ParamError> {
    let track = crate::cleanup::contacts::detect_contacts(clip, roles, contacts)?;
    let input = AnnotationInput::new(clip, roles, params);
    let labels = detect_all(&input, &track, params)?;
    Ok((track, labels))
}
