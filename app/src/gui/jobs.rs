//! Background work: [`BackgroundJob`], the one job type for every thread the workstation
//! starts (loading a take, training, driving): spawned by name, it sends messages the UI
//! drains each frame, wakes the UI when it has news, can be asked to stop, and is stopped
//! and joined when dropped. [`LoadJob`] loads a take on one; [`CleanupJob`] cleans the open
//! take with the latest parameters asked.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, Sender, TryRecvError, channel};
use std::sync::{Arc, Condvar, Mutex, PoisonError};
use std::thread::JoinHandle;
use std::time::Duration;

use ringside_core::Capture;
use ringside_core::cleanup::CleanupParams;

use super::document::{Cleaned, Document};
use super::error::GuiError;

/// A panel that runs work in the background, polled the same way once a frame: it takes in
/// what its worker sent and says what the user should hear.
pub trait PanelJob {
    /// Takes the worker's news; a message for the status line when there is one.
    fn poll_news(&mut self) -> Option<String>;
}

/// What a job's worker sends through: each message wakes the UI.
pub struct Outbox<M> {
    tx: Sender<M>,
    wake: Box<dyn Fn() + Send>,
    stop: Arc<AtomicBool>,
}

impl<M> Outbox<M> {
    /// Sends a message and wakes the UI (a UI that has gone away is ignored).
    pub fn send(&self, message: M) {
        let _ = self.tx.send(message);
        (self.wake)();
    }

    /// Wakes the UI without a message (shared state changed).
    pub fn wake(&self) {
        (self.wake)();
    }

    /// True once the UI asked the job to stop.
    #[must_use]
    pub fn stop_requested(&self) -> bool {
        self.stop.load(Ordering::SeqCst)
    }
}

/// What polling a job gives.
#[derive(Debug, PartialEq)]
pub enum Polled<M> {
    /// A message.
    Message(M),
    /// Nothing new.
    Empty,
    /// The worker has ended and every message was taken.
    Finished,
}

/// A job on a named thread.
pub struct BackgroundJob<M> {
    rx: Receiver<M>,
    stop: Arc<AtomicBool>,
    handle: Option<JoinHandle<()>>,
    /// The worker's panic message, if it panicked (also logged).
    failure: Arc<Mutex<Option<String>>>,
}

impl<M: Send + 'static> BackgroundJob<M> {
    /// Runs `work` on a thread named `name`; it sends through the [`Outbox`], and `wake`
    /// runs on the worker whenever it sends (and once when it ends).
    pub fn spawn(
        name: &str,
        wake: impl Fn() + Send + 'static,
        work: impl FnOnce(&Outbox<M>) + Send + 'static,
    ) -> std::io::Result<Self> {
        let (tx, rx) = channel();
        let stop = Arc::new(AtomicBool::new(false));
        let outbox = Outbox {
            tx,
            wake: Box::new(wake),
            stop: stop.clone(),
        };
        let failure = Arc::new(Mutex::new(None));
        let failed = failure.clone();
        let thread = name.to_owned();
        let handle = std::thread::Builder::new()
            .name(name.to_owned())
            .spawn(move || {
                // A panic is kept and shown, never swallowed by the join.
                let run = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| work(&outbox)));
                if let Err(payload) = run {
                    let text = payload
                        .downcast_ref::<&str>()
                        .map(|s| (*s).to_owned())
                        .or_else(|| payload.downcast_ref::<String>().cloned())
                        .unwrap_or_else(|| "a panic without a message".to_owned());
                    log::error!("{thread}: {text}");
                    *failed
                        .lock()
                        .unwrap_or_else(std::sync::PoisonError::into_inner) = Some(text);
                }
                outbox.wake();
            })?;
        Ok(Self {
            rx,
            stop,
            handle: Some(handle),
            failure,
        })
    }
}

impl<M> BackgroundJob<M> {
    /// The next message, if any.
    #[must_use]
    pub fn poll(&self) -> Polled<M> {
        match self.rx.try_recv() {
            Ok(m) => Polled::Message(m),
            Err(TryRecvError::Empty) => Polled::Empty,
            Err(TryRecvError::Disconnected) => Polled::Finished,
        }
    }

    /// Asks the worker to stop (it looks at [`Outbox::stop_requested`]).
    pub fn stop(&self) {
        self.stop.store(true, Ordering::SeqCst);
    }

    /// True once a stop was asked.
    #[must_use]
    pub fn stopping(&self) -> bool {
        self.stop.load(Ordering::SeqCst)
    }

    /// True while the worker runs.
    #[must_use]
    pub fn running(&self) -> bool {
        self.handle.as_ref().is_some_and(|h| !h.is_finished())
    }

    /// What the worker panicked with, once it has.
    #[must_use]
    pub fn failure(&self) -> Option<String> {
        self.failure
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .clone()
    }

    /// Lets the worker finish on its own: it is asked to stop and not waited for (replacing
    /// a load or a cleanup must not hold up the UI thread).
    pub fn detach(mut self) {
        self.stop();
        self.handle.take();
    }

    /// Why a worker ended without its last message: its panic, or `what` stopped.
    #[must_use]
    pub fn ended_text(&self, what: &str) -> String {
        match self.failure() {
            Some(panic) => format!("{what} failed: {panic}"),
            None => format!("{what} stopped unexpectedly"),
        }
    }
}

impl<M> Drop for BackgroundJob<M> {
    fn drop(&mut self) {
        self.stop();
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

/// A take being loaded (a load cannot be cut short mid-parse: dropping the job waits for
/// it and discards the result).
pub struct LoadJob {
    /// The file.
    pub path: PathBuf,
    job: BackgroundJob<Result<Document, GuiError>>,
}

impl LoadJob {
    /// Starts loading `path`; `on_done` runs on the worker when it finishes (to wake the UI).
    pub fn start(path: PathBuf, on_done: impl Fn() + Send + 'static) -> std::io::Result<Self> {
        let p = path.clone();
        let job = BackgroundJob::spawn("ringside-load", on_done, move |out| {
            out.send(Document::load(&p).map_err(GuiError::of));
        })?;
        Ok(Self { path, job })
    }

    /// Gives up on the load without waiting for it (a new one replaces it).
    pub fn abandon(self) {
        self.job.detach();
    }

    /// The result once ready.
    pub fn poll(&mut self) -> Option<Result<Document, GuiError>> {
        match self.job.poll() {
            Polled::Message(r) => Some(r),
            Polled::Empty => None,
            Polled::Finished => Some(Err(GuiError::file(
                &self.path,
                self.job.ended_text("the loader"),
            ))),
        }
    }
}

/// A cleanup answered: the parameters asked and the result (or what went wrong).
pub type CleanupAnswer = (CleanupParams, Result<Arc<Cleaned>, GuiError>);

/// The latest cleanup request and a bell the worker waits on.
type RequestSlot = Arc<(Mutex<Option<CleanupParams>>, Condvar)>;

/// Cleans one capture on a worker, the latest request winning: requests made while it
/// works replace one another, and only the last is computed next.
pub struct CleanupJob {
    slot: RequestSlot,
    /// Asked and not yet answered.
    asked: Option<CleanupParams>,
    job: Option<BackgroundJob<CleanupAnswer>>,
}

impl CleanupJob {
    /// A worker for `capture`; `wake` runs on it when an answer is ready.
    pub fn start(capture: Arc<Capture>, wake: impl Fn() + Send + 'static) -> std::io::Result<Self> {
        let slot: RequestSlot = Arc::default();
        let requests = slot.clone();
        let job = BackgroundJob::spawn("ringside-cleanup", wake, move |out| {
            let (lock, bell) = &*requests;
            while !out.stop_requested() {
                let next = {
                    let mut asked = lock.lock().unwrap_or_else(PoisonError::into_inner);
                    if asked.is_none() {
                        asked = bell
                            .wait_timeout(asked, Duration::from_millis(200))
                            .unwrap_or_else(PoisonError::into_inner)
                            .0;
                    }
                    asked.take()
                };
                if let Some(params) = next {
                    let result = Cleaned::compute(&capture, &params)
                        .map(Arc::new)
                        .map_err(GuiError::of);
                    out.send((params, result));
                }
            }
        })?;
        Ok(Self {
            slot,
            asked: None,
            job: Some(job),
        })
    }

    /// Asks for `params` (nothing new when it is what was last asked).
    pub fn ask(&mut self, params: CleanupParams) {
        if self.asked == Some(params) {
            return;
        }
        self.asked = Some(params);
        let (lock, bell) = &*self.slot;
        *lock.lock().unwrap_or_else(PoisonError::into_inner) = Some(params);
        bell.notify_one();
    }

    /// The answers ready, oldest first; an `Err` whose parameters are the default when the
    /// worker itself failed.
    pub fn poll(&mut self) -> Vec<CleanupAnswer> {
        let mut answers = Vec::new();
        let Some(job) = self.job.as_ref() else {
            return answers;
        };
        loop {
            match job.poll() {
                Polled::Message(answer) => {
                    if self.asked == Some(answer.0) {
                        self.asked = None;
                    }
                    answers.push(answer);
                }
                Polled::Empty => break,
                Polled::Finished => {
                    let params = self.asked.take().unwrap_or_default();
                    answers.push((params, Err(GuiError::Ended(job.ended_text("cleanup")))));
                    self.job = None;
                    break;
                }
            }
        }
        answers
    }

    /// True while a request is unanswered.
    #[must_use]
    pub fn busy(&self) -> bool {
        self.asked.is_some()
    }

    /// False once the worker has ended (it failed; its last answer said why).
    #[must_use]
    pub fn alive(&self) -> bool {
        self.job.is_some()
    }
}

impl Drop for CleanupJob {
    fn drop(&mut self) {
        // A cleanup under way finishes on its own; the UI does not wait for it.
        if let Some(job) = self.job.take() {
            job.detach();
        }
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;
    use std::sync::atomic::{AtomicUsize, Ordering};

    use super::{BackgroundJob, Polled};

    /// Messages arrive in order and wake the UI each; a stop is seen by the worker; the end
    /// is reported once every message was taken.
    #[test]
    fn a_job_sends_wakes_stops_and_finishes() {
        let wakes = Arc::new(AtomicUsize::new(0));
        let w = wakes.clone();
        let job = BackgroundJob::spawn(
            "ringside-test-job",
            move || {
                w.fetch_add(1, Ordering::SeqCst);
            },
            |out| {
                out.send(1);
                out.send(2);
                while !out.stop_requested() {
                    std::thread::yield_now();
                }
                out.send(3);
            },
        )
        .unwrap();
        let mut got = Vec::new();
        while got.len() < 2 {
            if let Polled::Message(m) = job.poll() {
                got.push(m);
            }
        }
        assert!(job.running());
        job.stop();
        assert!(job.stopping());
        loop {
            match job.poll() {
                Polled::Message(m) => got.push(m),
                Polled::Empty => std::thread::yield_now(),
                Polled::Finished => break,
            }
        }
        assert_eq!(got, [1, 2, 3]);
        // Three sends and the end.
        assert_eq!(wakes.load(Ordering::SeqCst), 4);
    }

    /// A worker that panics says so: the message is kept for the UI.
    #[test]
    fn a_panic_in_the_worker_is_reported() {
        let job = BackgroundJob::<()>::spawn(
            "ringside-test-panic",
            || {},
            |_| {
                panic!("the model file vanished");
            },
        )
        .expect("thread");
        while job.running() {
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
        assert_eq!(job.poll(), Polled::Finished);
        assert_eq!(job.failure().as_deref(), Some("the model file vanished"));
        assert_eq!(
            job.ended_text("driving"),
            "driving failed: the model file vanished"
        );
    }
}
