//! A copy of the open take as it is now (the clip shown, its roles, contacts, labels and
//! fingerprint): what a background job that cuts rows from it (training, driving) owns.

use ringside_core::annotate::Label;
use ringside_core::cleanup::contacts::ContactTrack;
use ringside_core::features::dataset::{DatasetParams, LabelledClip};
use ringside_core::io::take::Fingerprint;
use ringside_core::{Clip, RoleTable};

use super::document::Document;

/// Rows to cut from one take: copies of what the worker needs.
#[derive(Clone)]
pub struct TakeRows {
    /// Name for messages.
    pub name: String,
    /// The clip as shown (cleaned when cleanup is on).
    pub clip: Clip,
    /// Its roles.
    pub roles: RoleTable,
    /// Its contacts.
    pub contacts: ContactTrack,
    /// Its labels.
    pub labels: Vec<Label>,
    /// The capture's fingerprint (recorded in the dataset header).
    pub fingerprint: Fingerprint,
    /// How rows are cut.
    pub params: DatasetParams,
}

impl TakeRows {
    /// The take as the pipeline takes it.
    #[must_use]
    pub fn as_labelled(&self) -> LabelledClip<'_> {
        LabelledClip {
            name: &self.name,
            clip: &self.clip,
            roles: &self.roles,
            contacts: &self.contacts,
            labels: &self.labels,
            fingerprint: Some(&self.fingerprint),
        }
    }

    /// The open take as it is now (the clip shown, its contacts and labels).
    #[must_use]
    pub fn of_document(doc: &Document, params: DatasetParams) -> Self {
        Self {
            name: doc.path.display().to_string(),
            clip: doc.clip().clone(),
            roles: doc.capture.roles.clone(),
            contacts: doc.contacts().clone(),
            labels: doc.labels.labels().to_vec(),
            fingerprint: doc.fingerprint.clone(),
            params,
        }
    }
}
