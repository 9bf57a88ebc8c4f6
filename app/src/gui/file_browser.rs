//! The workstation's file dialog, drawn in the window: it works the same on every desktop
//! and under Xvfb, where the system dialog (rfd's portal) may be missing and would do
//! nothing. A path bar, Up, the folder's entries (folders first, then the files the dialog
//! is for), a name field when saving, and a button that tries the system dialog instead.

use std::path::{Path, PathBuf};

use egui::Ui;

/// What a file is being chosen for; the app acts on the chosen path.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Browse {
    /// A capture to open.
    OpenTake,
    /// A folder of captures for the Takes tab.
    OpenFolder,
    /// The Train tab's folder of takes.
    TrainFolder,
    /// Where the Train tab saves its model.
    SaveModel,
    /// The model the Drive tab drives.
    DriveModel,
    /// Where the expert activations go (CSV).
    SaveCsv,
}

impl Browse {
    fn title(self) -> &'static str {
        match self {
            Self::OpenTake => "Open a capture",
            Self::OpenFolder => "Open a folder of captures",
            Self::TrainFolder => "Folder of takes to train on",
            Self::SaveModel => "Save the model as",
            Self::DriveModel => "Choose a model",
            Self::SaveCsv => "Export the expert activations as",
        }
    }

    /// File extensions listed (none: folders only).
    fn extensions(self) -> &'static [&'static str] {
        match self {
            Self::OpenTake => &["bvh", "mvnx", "glb", "gltf", "fbx"],
            Self::SaveModel | Self::DriveModel => &["safetensors"],
            Self::SaveCsv => &["csv"],
            Self::OpenFolder | Self::TrainFolder => &[],
        }
    }

    fn picks_folder(self) -> bool {
        self.extensions().is_empty()
    }

    fn saves(self) -> bool {
        matches!(self, Self::SaveModel | Self::SaveCsv)
    }

    /// The file name a save starts with.
    fn default_name(self) -> &'static str {
        match self {
            Self::SaveCsv => "gating.csv",
            _ => "model.safetensors",
        }
    }

    /// The system dialog for the same purpose (blocks until it closes; `None` when it was
    /// cancelled or could not open).
    fn system_dialog(self, dir: &Path, name: &str) -> Option<PathBuf> {
        let d = rfd::FileDialog::new().set_directory(dir);
        if self.picks_folder() {
            return d.pick_folder();
        }
        let d = d.add_filter(self.title(), self.extensions());
        if self.saves() {
            d.set_file_name(name).save_file()
        } else {
            d.pick_file()
        }
    }
}

/// One entry of the listed folder.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Entry {
    /// Its path.
    pub path: PathBuf,
    /// True for a folder.
    pub folder: bool,
}

/// The folder's sub-folders (not hidden ones), then its files with one of `extensions`
/// (case-insensitive), each group sorted by name.
pub fn list(dir: &Path, extensions: &[&str]) -> Result<Vec<Entry>, String> {
    let read = std::fs::read_dir(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let mut entries: Vec<Entry> = read
        .flatten()
        .filter_map(|e| {
            let path = e.path();
            let name = path.file_name()?.to_string_lossy().into_owned();
            if name.starts_with('.') {
                return None;
            }
            let folder = path.is_dir();
            let wanted = folder
                || path.extension().is_some_and(|x| {
                    let x = x.to_string_lossy();
                    extensions.iter().any(|w| x.eq_ignore_ascii_case(w))
                });
            (wanted && (folder || !extensions.is_empty())).then_some(Entry { path, folder })
        })
        .collect();
    entries.sort_by(|a, b| b.folder.cmp(&a.folder).then_with(|| a.path.cmp(&b.path)));
    Ok(entries)
}

/// What a frame of the browser ended with.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Outcome {
    /// Still choosing.
    Open,
    /// This path was chosen.
    Chosen(PathBuf),
    /// Closed without a choice.
    Cancelled,
}

/// The open dialog.
pub struct FileBrowser {
    /// What the path is for.
    pub purpose: Browse,
    dir: PathBuf,
    dir_text: String,
    entries: Result<Vec<Entry>, String>,
    selected: Option<PathBuf>,
    /// The file name typed (saving).
    name: String,
    note: Option<String>,
}

impl FileBrowser {
    /// A browser for `purpose` showing `start`'s folder (`start` itself when it is a folder;
    /// its file name fills the name field when saving).
    #[must_use]
    pub fn new(purpose: Browse, start: Option<&Path>) -> Self {
        let cwd = std::env::current_dir().unwrap_or_else(|_| PathBuf::from("/"));
        let (dir, name) = match start {
            Some(p) if p.is_dir() => (p.to_owned(), String::new()),
            Some(p) => (
                p.parent()
                    .filter(|d| d.is_dir())
                    .map_or(cwd.clone(), Path::to_owned),
                p.file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_default(),
            ),
            None => (cwd, String::new()),
        };
        let name = if purpose.saves() && (name.is_empty() || start.is_some_and(Path::is_dir)) {
            purpose.default_name().to_owned()
        } else {
            name
        };
        let mut b = Self {
            purpose,
            dir: PathBuf::new(),
            dir_text: String::new(),
            entries: Ok(Vec::new()),
            selected: None,
            name,
            note: None,
        };
        b.enter(dir);
        b
    }

    /// Shows `dir`'s entries.
    pub fn enter(&mut self, dir: PathBuf) {
        self.entries = list(&dir, self.purpose.extensions());
        self.dir_text = dir.display().to_string();
        self.dir = dir;
        self.selected = None;
    }

    /// The folder shown.
    #[must_use]
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The path the OK button would choose now, if any.
    fn choice(&self) -> Option<PathBuf> {
        if self.purpose.picks_folder() {
            return Some(self.selected.clone().unwrap_or_else(|| self.dir.clone()));
        }
        if self.purpose.saves() {
            let name = self.name.trim();
            if name.is_empty() || name.contains(std::path::MAIN_SEPARATOR) {
                return None;
            }
            let mut p = self.dir.join(name);
            if p.extension().is_none() {
                p.set_extension(self.purpose.extensions()[0]);
            }
            return Some(p);
        }
        self.selected.clone().filter(|p| p.is_file())
    }

    /// Draws the dialog for one frame.
    pub fn show(&mut self, ctx: &egui::Context) -> Outcome {
        let mut outcome = Outcome::Open;
        let mut open = true;
        egui::Window::new(self.purpose.title())
            .id(egui::Id::unique("ringside_file_browser"))
            .open(&mut open)
            .collapsible(false)
            .default_size([560.0, 420.0])
            .show(ctx, |ui| outcome = self.body(ui));
        if !open {
            outcome = Outcome::Cancelled;
        }
        outcome
    }

    fn body(&mut self, ui: &mut Ui) -> Outcome {
        let mut outcome = Outcome::Open;
        let mut go: Option<PathBuf> = None;
        ui.horizontal(|ui| {
            if ui.button("Up").clicked()
                && let Some(parent) = self.dir.parent()
            {
                go = Some(parent.to_owned());
            }
            let edit =
                ui.add(egui::TextEdit::singleline(&mut self.dir_text).desired_width(f32::INFINITY));
            if edit.lost_focus() && ui.input(|i| i.key_pressed(egui::Key::Enter)) {
                go = Some(PathBuf::from(self.dir_text.trim()));
            }
        });
        ui.separator();
        let footer = if self.purpose.saves() { 64.0 } else { 40.0 };
        egui::ScrollArea::vertical()
            .max_height((ui.available_height() - footer).max(80.0))
            .auto_shrink([false, false])
            .show(ui, |ui| match &self.entries {
                Err(e) => {
                    ui.colored_label(ui.visuals().error_fg_color, e);
                }
                Ok(entries) if entries.is_empty() => {
                    ui.weak("(nothing to choose here)");
                }
                Ok(entries) => {
                    for e in entries {
                        let name = e
                            .path
                            .file_name()
                            .map(|n| n.to_string_lossy().into_owned())
                            .unwrap_or_default();
                        let text = if e.folder { format!("{name}/") } else { name };
                        let chosen = self.selected.as_ref() == Some(&e.path);
                        let r = ui.selectable_label(chosen, text);
                        if r.double_clicked() {
                            if e.folder {
                                go = Some(e.path.clone());
                            } else {
                                outcome = Outcome::Chosen(e.path.clone());
                            }
                        } else if r.clicked() {
                            if e.folder && !self.purpose.picks_folder() {
                                go = Some(e.path.clone());
                            } else {
                                self.selected = Some(e.path.clone());
                                if self.purpose.saves()
                                    && let Some(n) = e.path.file_name()
                                {
                                    self.name = n.to_string_lossy().into_owned();
                                }
                            }
                        }
                    }
                }
            });
        if let Some(dir) = go {
            if dir.is_dir() {
                self.enter(dir);
            } else {
                self.note = Some(format!("{}: not a folder", dir.display()));
            }
        }
        ui.separator();
        if self.purpose.saves() {
            ui.horizontal(|ui| {
                ui.label("Name:");
                ui.text_edit_singleline(&mut self.name);
            });
        }
        let choice = self.choice();
        ui.horizontal(|ui| {
            let ok = if self.purpose.saves() {
                "Save"
            } else if self.purpose.picks_folder() {
                "Choose this folder"
            } else {
                "Open"
            };
            if ui
                .add_enabled(choice.is_some(), egui::Button::new(ok))
                .clicked()
                && let Some(p) = choice.clone()
            {
                outcome = Outcome::Chosen(p);
            }
            if ui.button("Cancel").clicked() {
                outcome = Outcome::Cancelled;
            }
            if ui
                .button("System dialog...")
                .on_hover_text("The desktop's own file dialog, where there is one")
                .clicked()
            {
                match self.purpose.system_dialog(&self.dir, &self.name) {
                    Some(p) => outcome = Outcome::Chosen(p),
                    None => {
                        self.note = Some(
                            "the system dialog was cancelled or is not available here".to_owned(),
                        );
                    }
                }
            }
        });
        if let Some(p) = choice
            .as_ref()
            .filter(|p| self.purpose.saves() && p.exists())
        {
            ui.label(format!("{} exists and will be replaced", p.display()));
        }
        if let Some(n) = &self.note {
            ui.weak(n.as_str());
        }
        outcome
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Folders first, then only the wanted files (any case), hidden entries left out.
    #[test]
    fn a_folder_lists_its_folders_then_the_wanted_files() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path();
        for d in ["b_sub", "a_sub", ".hidden"] {
            std::fs::create_dir_all(dir.join(d)).unwrap();
        }
        for f in ["z.bvh", "A.MVNX", "notes.txt", ".x.bvh", "m.safetensors"] {
            std::fs::write(dir.join(f), b"").unwrap();
        }
        let names = |exts: &[&str]| -> Vec<String> {
            list(dir, exts)
                .unwrap()
                .iter()
                .map(|e| e.path.file_name().unwrap().to_string_lossy().into_owned())
                .collect()
        };
        assert_eq!(
            names(&["bvh", "mvnx"]),
            ["a_sub", "b_sub", "A.MVNX", "z.bvh"]
        );
        assert_eq!(
            names(&[]),
            ["a_sub", "b_sub"],
            "a folder dialog lists folders"
        );
        let b = FileBrowser::new(Browse::SaveModel, Some(&dir.join("new")));
        assert_eq!(b.choice(), Some(dir.join("new.safetensors")));
        let missing = list(&dir.join("nope"), &[]).unwrap_err();
        assert!(missing.contains("nope"), "{missing}");
    }
}
