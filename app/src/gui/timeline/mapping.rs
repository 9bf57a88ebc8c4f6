//! The timeline's coordinate math: frame <-> x pixel, zoom about a point, pan. Pure, so it
//! is unit-tested apart from painting (rerun's `TimeRangesUi` idea).

/// Maps frames to x coordinates of a timeline strip.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TimelineMapping {
    /// Left edge of the strip, points.
    pub left_px: f32,
    /// Width of the strip, points (> 0).
    pub width_px: f32,
    /// Frame shown at the left edge (may be fractional).
    pub first_frame: f64,
    /// Frames across the whole width (> 0).
    pub visible_frames: f64,
}

impl TimelineMapping {
    /// Smallest span the zoom allows, frames.
    pub const MIN_VISIBLE_FRAMES: f64 = 10.0;

    /// A mapping showing all `frames` of a take.
    #[must_use]
    pub fn whole(left_px: f32, width_px: f32, frames: usize) -> Self {
        Self {
            left_px,
            width_px: width_px.max(1.0),
            first_frame: 0.0,
            visible_frames: (frames.max(1)) as f64,
        }
    }

    /// Points per frame.
    #[must_use]
    pub fn px_per_frame(&self) -> f64 {
        f64::from(self.width_px) / self.visible_frames
    }

    /// x of a (fractional) frame.
    #[must_use]
    pub fn frame_to_x(&self, frame: f64) -> f32 {
        (f64::from(self.left_px) + (frame - self.first_frame) * self.px_per_frame()) as f32
    }

    /// Fractional frame at x.
    #[must_use]
    pub fn x_to_frame(&self, x: f32) -> f64 {
        self.first_frame + f64::from(x - self.left_px) / self.px_per_frame()
    }

    /// Nearest whole frame at x, clamped to `0..frames`.
    #[must_use]
    pub fn x_to_frame_index(&self, x: f32, frames: usize) -> usize {
        let f = self.x_to_frame(x).round();
        if f <= 0.0 {
            0
        } else {
            (f as usize).min(frames.saturating_sub(1))
        }
    }

    /// Zooms by `factor` (> 1 zooms in) keeping the frame under `x` fixed, limited to
    /// `MIN_VISIBLE_FRAMES..=frames`.
    pub fn zoom_about(&mut self, x: f32, factor: f64, frames: usize) {
        let anchor = self.x_to_frame(x);
        let visible = (self.visible_frames / factor)
            .clamp(Self::MIN_VISIBLE_FRAMES, (frames.max(1)) as f64 * 1.05);
        self.visible_frames = visible;
        self.first_frame = anchor - f64::from(x - self.left_px) / self.px_per_frame();
        self.clamp(frames);
    }

    /// Pans by `dx` points (positive moves the content right).
    pub fn pan_px(&mut self, dx: f32, frames: usize) {
        self.first_frame -= f64::from(dx) / self.px_per_frame();
        self.clamp(frames);
    }

    /// Keeps the view inside the take (with a little slack at the ends).
    pub fn clamp(&mut self, frames: usize) {
        let frames = frames.max(1) as f64;
        let slack = 0.025 * self.visible_frames;
        self.first_frame = self
            .first_frame
            .clamp(-slack, (frames - self.visible_frames + slack).max(-slack));
    }

    /// Makes `frame` visible, scrolling the least.
    pub fn follow(&mut self, frame: usize, frames: usize) {
        let f = frame as f64;
        if f < self.first_frame {
            self.first_frame = f;
        } else if f > self.first_frame + self.visible_frames {
            self.first_frame = f - self.visible_frames;
        }
        self.clamp(frames);
    }
}

#[cfg(test)]
mod tests {
    use super::TimelineMapping;

    #[test]
    fn every_pixel_round_trips_at_several_zoom_levels() {
        for (visible, first) in [
            (36_000.0, 0.0),
            (7200.0, 100.0),
            (600.0, 12_345.5),
            (10.0, 7.25),
        ] {
            let m = TimelineMapping {
                left_px: 37.0,
                width_px: 1200.0,
                first_frame: first,
                visible_frames: visible,
            };
            for px in 0..=1200 {
                let x = 37.0 + px as f32;
                let back = m.frame_to_x(m.x_to_frame(x));
                assert!(
                    (back - x).abs() < 1e-3,
                    "zoom {visible}: pixel {x} came back as {back}"
                );
            }
            // And whole frames land where they should.
            let f = first + visible / 2.0;
            assert!((m.x_to_frame(m.frame_to_x(f)) - f).abs() < 1e-6);
        }
    }

    #[test]
    fn zoom_keeps_the_frame_under_the_cursor() {
        let mut m = TimelineMapping::whole(0.0, 1000.0, 36_000);
        let x = 250.0;
        let before = m.x_to_frame(x);
        m.zoom_about(x, 4.0, 36_000);
        assert!((m.visible_frames - 9000.0).abs() < 1e-9);
        assert!((m.x_to_frame(x) - before).abs() < 1e-6);
        // Zoom is limited.
        for _ in 0..40 {
            m.zoom_about(x, 4.0, 36_000);
        }
        assert!((m.visible_frames - TimelineMapping::MIN_VISIBLE_FRAMES).abs() < 1e-9);
    }

    #[test]
    fn pan_moves_by_pixels_and_stays_inside_the_take() {
        let mut m = TimelineMapping {
            left_px: 0.0,
            width_px: 100.0,
            first_frame: 500.0,
            visible_frames: 100.0,
        };
        m.pan_px(-50.0, 10_000);
        assert!((m.first_frame - 550.0).abs() < 1e-9);
        m.pan_px(1e6, 10_000);
        assert!(m.first_frame >= -2.5 - 1e-9 && m.first_frame <= 0.0);
        assert_eq!(m.x_to_frame_index(-500.0, 10_000), 0);
        assert_eq!(m.x_to_frame_index(1e7, 10_000), 9999);
    }
}
