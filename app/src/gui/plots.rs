//! Plot helpers the Train and Drive tabs share: expert activations as one line per expert
//! and as one bar per expert, both on a 0-1 scale.

use egui::Ui;
use egui_plot::{Bar, BarChart, Legend, Line, Plot, PlotPoints};

/// One line per expert (`points(k)` gives expert `k`'s (x, activation) points).
pub fn expert_lines(
    ui: &mut Ui,
    id: &str,
    height: f32,
    experts: usize,
    points: impl Fn(usize) -> Vec<[f64; 2]>,
) {
    Plot::new(id)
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
    Plot::new(id)
        .height(height)
        .include_y(0.0)
        .include_y(1.0)
        .show(ui, |plot| plot.bar_chart(BarChart::new(name, bars)));
}
