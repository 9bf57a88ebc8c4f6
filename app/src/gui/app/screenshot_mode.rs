//! Screenshot mode (`ringside --screenshot PNG`): render a few frames, write the window
//! image, report whether it had content, and quit.

use super::RingsideApp;

impl RingsideApp {
    /// Counts rendered frames, asks for the screenshot at the fifth and quits once written.
    pub(super) fn screenshot_step(&mut self, ctx: &egui::Context) {
        let Some((path, frames)) = self.screenshot.as_mut() else {
            return;
        };
        if self.doc.is_none() && self.loading.is_some() {
            ctx.request_repaint();
            return;
        }
        *frames += 1;
        ctx.request_repaint();
        if *frames == 5 {
            let path = path.clone();
            let ok = self.screenshot_ok.clone();
            let ctx2 = ctx.clone();
            ctx.request_screenshot(move |image| {
                let result = crate::gui::screenshot::write_png(&path, &image);
                ok.store(
                    if result.is_ok_and(|distinct| distinct > 16) {
                        1
                    } else {
                        2
                    },
                    std::sync::atomic::Ordering::SeqCst,
                );
                ctx2.request_repaint();
            });
        }
        if *frames > 5 && self.screenshot_ok.load(std::sync::atomic::Ordering::SeqCst) != 0 {
            self.quit = true;
            ctx.send_viewport_cmd(egui::ViewportCommand::Close);
        }
        if *frames > 600 {
            self.messages.push("screenshot timed out".to_owned());
            self.screenshot_ok
                .store(2, std::sync::atomic::Ordering::SeqCst);
            self.quit = true;
            ctx.send_viewport_cmd(egui::ViewportCommand::Close);
        }
    }
}
