//! What goes wrong in the workstation, typed: every failure a job or an action reports keeps
//! the error it came from and that error's causes, and becomes one line of the status log
//! through [`GuiError::text`] (each cause said once).

use std::error::Error;
use std::path::{Path, PathBuf};

use ringside_core::annotate::Track;

/// Any error a job passes on with its causes.
pub type BoxError = Box<dyn Error + Send + Sync + 'static>;

/// A failure of a job or an action.
#[derive(Debug, thiserror::Error)]
pub enum GuiError {
    /// Something the action needs is not chosen yet (a take, a model, a folder).
    #[error("{0}")]
    Missing(&'static str),
    /// A file (a take, a model, a target set, a result) that did not open, read, fit or
    /// save; the source says why.
    #[error("{}", path.display())]
    File {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: BoxError,
    },
    /// A step of a job that failed (the controller's start, a training run): what, and why.
    #[error("{what}")]
    Step {
        /// The step.
        what: String,
        /// Why.
        #[source]
        source: BoxError,
    },
    /// A worker thread that could not be started.
    #[error("cannot start {what}")]
    Spawn {
        /// The job.
        what: &'static str,
        /// The operating system's answer.
        #[source]
        source: std::io::Error,
    },
    /// A worker that ended without its answer (it panicked or stopped).
    #[error("{0}")]
    Ended(String),
    /// A failure said as it is (a take's load, a cleanup): the error and its causes.
    #[error(transparent)]
    Failed(BoxError),
    /// A manual label asked where one of its track already is.
    #[error("a {track:?} label already covers frame {frame}")]
    LabelCovered {
        /// The track.
        track: Track,
        /// The frame clicked.
        frame: usize,
    },
    /// A training preset nobody defined.
    #[error("unknown preset `{0}`")]
    UnknownPreset(String),
}

impl GuiError {
    /// `path` failed for `source`.
    pub fn file(path: &Path, source: impl Into<BoxError>) -> Self {
        Self::File {
            path: path.to_owned(),
            source: source.into(),
        }
    }

    /// An error of the core's (its causes kept), said as it is.
    #[must_use]
    pub fn of(error: anyhow::Error) -> Self {
        Self::Failed(error.into())
    }

    /// `what` failed for `source`.
    pub fn step(what: impl Into<String>, source: impl Into<BoxError>) -> Self {
        Self::Step {
            what: what.into(),
            source: source.into(),
        }
    }

    /// Starting the worker for `what` failed.
    #[must_use]
    pub fn spawn(what: &'static str, source: std::io::Error) -> Self {
        Self::Spawn { what, source }
    }

    /// The line for the status log: this error and each cause under it, each said once.
    #[must_use]
    pub fn text(&self) -> String {
        crate::error_text::chain_text(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_file_error_keeps_its_cause_and_says_it_once() {
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "no such file");
        let e = GuiError::file(Path::new("m.safetensors"), io);
        assert_eq!(e.text(), "m.safetensors: no such file");
        let cause = e.source().and_then(|s| s.downcast_ref::<std::io::Error>());
        assert_eq!(
            cause.map(std::io::Error::kind),
            Some(std::io::ErrorKind::NotFound)
        );
        // An anyhow error (a take's load) keeps its chain inside.
        let load = anyhow::anyhow!("line 3: a bad channel count").context("take.bvh");
        let e = GuiError::step("opening", load);
        assert_eq!(e.text(), "opening: take.bvh: line 3: a bad channel count");
        let e = GuiError::of(anyhow::anyhow!("no frames").context("cleanup"));
        assert_eq!(e.text(), "cleanup: no frames");
        let e = GuiError::spawn("the loader", std::io::Error::other("out of threads"));
        assert_eq!(e.text(), "cannot start the loader: out of threads");
    }
}
