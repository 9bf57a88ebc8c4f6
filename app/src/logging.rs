//! The program's logger: `env_logger`'s filter and format on stderr (`RUST_LOG` respected,
//! warnings and errors by default), and the most recent records kept in memory for the
//! workstation's log window ([`recent`]).

use std::collections::VecDeque;
use std::sync::{Mutex, OnceLock, PoisonError};
use std::time::SystemTime;

/// Records the log window keeps (older ones are dropped).
const KEPT: usize = 500;

/// One record as the log window shows it.
#[derive(Clone, Debug, PartialEq)]
pub struct LogLine {
    /// When it was logged.
    pub at: SystemTime,
    /// Its level.
    pub level: log::Level,
    /// The module that logged it.
    pub target: String,
    /// The message.
    pub text: String,
}

fn kept() -> &'static Mutex<VecDeque<LogLine>> {
    static KEPT_LINES: OnceLock<Mutex<VecDeque<LogLine>>> = OnceLock::new();
    KEPT_LINES.get_or_init(|| Mutex::new(VecDeque::with_capacity(KEPT)))
}

/// Keeps a record for the log window (the logger does this for every record it passes).
pub fn keep(level: log::Level, target: &str, text: String) {
    let mut lines = kept().lock().unwrap_or_else(PoisonError::into_inner);
    if lines.len() == KEPT {
        lines.pop_front();
    }
    lines.push_back(LogLine {
        at: SystemTime::now(),
        level,
        target: target.to_owned(),
        text,
    });
}

/// The records kept, oldest first.
#[must_use]
pub fn recent() -> Vec<LogLine> {
    kept()
        .lock()
        .unwrap_or_else(PoisonError::into_inner)
        .iter()
        .cloned()
        .collect()
}

/// `env_logger`'s logger, every record it passes also kept for the window.
struct Tee(env_logger::Logger);

impl log::Log for Tee {
    fn enabled(&self, metadata: &log::Metadata<'_>) -> bool {
        self.0.enabled(metadata)
    }

    fn log(&self, record: &log::Record<'_>) {
        if self.0.matches(record) {
            self.0.log(record);
            keep(record.level(), record.target(), record.args().to_string());
        }
    }

    fn flush(&self) {
        self.0.flush();
    }
}

/// Installs the logger (once; a second call changes nothing).
pub fn init() {
    // fbxcel warns of every quirk it tolerates (Blender's files give dozens); its errors
    // still come through, and the reader's own warnings reach the import report.
    let inner = env_logger::Builder::from_env(
        env_logger::Env::default().default_filter_or("warn,fbxcel=error"),
    )
    .build();
    let level = inner.filter();
    if log::set_boxed_logger(Box::new(Tee(inner))).is_ok() {
        log::set_max_level(level);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The window keeps the newest 500 records in order.
    #[test]
    fn the_newest_records_are_kept_in_order() {
        for i in 0..(KEPT + 20) {
            keep(log::Level::Warn, "ringside_test", format!("line {i}"));
        }
        let lines: Vec<String> = recent()
            .into_iter()
            .filter(|l| l.target == "ringside_test")
            .map(|l| l.text)
            .collect();
        assert!(lines.len() <= KEPT);
        assert_eq!(lines.last().map(String::as_str), Some("line 519"));
        let first: usize = lines[0]["line ".len()..].parse().unwrap();
        let n = lines.len();
        assert_eq!(first, KEPT + 20 - n, "consecutive up to the newest");
    }
}
