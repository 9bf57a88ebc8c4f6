//! Ringside's application crate: the `ringside` command line ([`cli`]) and the workstation
//! GUI ([`gui`]). With no sub-command the binary opens the GUI on the last take, or on the
//! shipped sample take.
//!
//! Data flow: both halves call `ringside_core` (import, cleanup, annotation, datasets) and
//! `ringside_trainer` (training, model files); the GUI keeps one document per open take,
//! edits it through commands, and trains on a background thread that reports back over a
//! channel. Errors reach the user as one line through [`error_text::error_text`]; driven
//! motion leaves as labelled BVH takes through [`motion_out`], and live through
//! `ringside serve` ([`cli::serve`]); [`logging`] sends log records to stderr and the
//! workstation's log window.

pub mod cli;
pub mod error_text;
pub mod gui;
pub mod logging;
pub mod motion_out;

/// The shipped sample take: `sample_data/` of the working directory, else of the source tree
/// this binary was built from.
#[must_use]
pub fn default_take() -> std::path::PathBuf {
    let relative = std::path::PathBuf::from("sample_data/sparring_2min.bvh");
    if relative.exists() {
        return relative;
    }
    std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join(relative)
}
