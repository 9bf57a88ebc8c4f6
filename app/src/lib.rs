//! Ringside's application crate: the `ringside` command line ([`cli`]) and the workstation
//! GUI ([`gui`]). With no sub-command the binary opens the GUI on the last take, or on the
//! shipped sample take.
//!
//! Data flow: both halves call `ringside_core` (import, cleanup, annotation) and, later,
//! `ringside_trainer`; the GUI keeps one document per open take and edits it through
//! commands.

pub mod cli;
pub mod gui;
