//! Plots of the side panel: the one constructor they all use (the wheel scrolls the panel,
//! not the plot), the train and validation colours, and expert activations as one line or
//! one bar per expert on a 0-1 scale.

use egui::{Color32, Ui};

use super::theme;
use egui_plot::{Bar, BarChart, Legend, Line, LineStyle, Plot, PlotPoints};

/// Training loss is dashed, validation solid, in every loss plot.
pub const TRAIN_STYLE: LineStyle = LineStyle::Dashed { length: 6.0 };
/// The (train, validation) colours of run `i` of `runs` in a loss plot: one run keeps
/// the single-run colours (as in the live loss plot); several get one colour each, train
/// told from validation by its dashes.
#[must_use]
pub fn loss_colors(i: usize, runs: usize) -> (Color32, Color32) {
    if runs <= 1 {
        (theme::TRAIN_LOSS, theme::VALIDATION_LOSS)
    } else {
        let c = theme::RUNS[i % theme::RUNS.len()];
        (c, c)
    }
}

/// What every side-panel plot says on hover about moving it.
pub const PLOT_HINT: &str = "Drag to pan, Ctrl+wheel to zoom, double-click to reset";

/// The egui id of the side-panel plot named `name` (the same wherever the panel puts it,
/// so its memory, the view it shows, can be read back).
#[must_use]
pub fn plot_id(name: &str) -> egui::Id {
    egui::Id::unique(("ringside_plot", name))
}

/// A plot inside the scrolling side panel: the mouse wheel scrolls the panel (a plot under
/// the pointer does not take it), Ctrl+wheel zooms, a drag pans and a double-click resets
/// the view to the data.
#[must_use]
pub fn panel_plot<'a>(id: &str) -> Plot<'a> {
    // Zoom, drag and double-click reset are egui_plot's defaults; only the wheel goes.
    Plot::new(id).id(plot_id(id)).allow_scroll(false)
}

/// One line per expert (`points(k)` gives expert `k`'s (x, activation) points).
pub fn expert_lines(
    ui: &mut Ui,
    id: &str,
    height: f32,
    experts: usize,
    points: impl Fn(usize) -> Vec<[f64; 2]>,
) {
    panel_plot(id)
        .height(height)
        .include_y(0.0)
        .include_y(1.0)
        .legend(Legend::default())
        .show(ui, |plot| {
            for k in 0..experts {
                plot.line(Line::new(
                    format!("expert {k}"),
                    PlotPoints::from(points(k)),
                ));
            }
        });
}

/// One bar per expert, named `name` in the plot.
pub fn expert_bars(ui: &mut Ui, id: &str, height: f32, name: &str, values: &[f64]) {
    let bars: Vec<Bar> = values
        .iter()
        .enumerate()
        .map(|(k, a)| Bar::new(k as f64, *a).width(0.8))
        .collect();
    panel_plot(id)
        .height(height)
        .include_y(0.0)
        .include_y(1.0)
        .show(ui, |plot| plot.bar_chart(BarChart::new(name, bars)));
}
