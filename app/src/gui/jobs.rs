//! Background loading: a one-shot job on a named thread that hands back a [`Document`].
//! Dropping the job joins its thread (a load cannot be cut short mid-parse, so the join
//! waits for it; the result is discarded).

use std::path::PathBuf;
use std::sync::mpsc::{Receiver, TryRecvError, channel};
use std::thread::JoinHandle;

use super::document::Document;

/// A take being loaded.
pub struct LoadJob {
    /// The file.
    pub path: PathBuf,
    rx: Receiver<Result<Document, String>>,
    handle: Option<JoinHandle<()>>,
}

impl LoadJob {
    /// Starts loading `path`; `on_done` runs on the worker when it finishes (to wake the UI).
    pub fn start(path: PathBuf, on_done: impl FnOnce() + Send + 'static) -> std::io::Result<Self> {
        let (tx, rx) = channel();
        let p = path.clone();
        let handle = std::thread::Builder::new()
            .name("ringside-load".to_owned())
            .spawn(move || {
                let result = Document::load(&p).map_err(|e| format!("{e:#}"));
                let _ = tx.send(result);
                on_done();
            })?;
        Ok(Self {
            path,
            rx,
            handle: Some(handle),
        })
    }

    /// The result once ready.
    pub fn poll(&mut self) -> Option<Result<Document, String>> {
        match self.rx.try_recv() {
            Ok(r) => Some(r),
            Err(TryRecvError::Empty) => None,
            Err(TryRecvError::Disconnected) => Some(Err(format!(
                "{}: the loader stopped unexpectedly",
                self.path.display()
            ))),
        }
    }
}

impl Drop for LoadJob {
    fn drop(&mut self) {
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}
