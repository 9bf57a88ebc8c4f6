//! Playback of the open take: the playhead, play/pause, speed and looping, as a small pure
//! type (no egui) that the playback bar, the keys and the timeline all move through.

/// The playhead and how it moves.
#[derive(Clone, Debug, PartialEq)]
pub struct Playback {
    /// The frame shown.
    pub frame: usize,
    /// True while playing.
    pub playing: bool,
    /// Playback speed (1 = real time).
    pub speed: f32,
    /// Time played but not yet turned into frames, seconds.
    accumulated_s: f64,
    /// Frames played over and over (first and last, inclusive), if any.
    pub loop_range: Option<(usize, usize)>,
}

impl Default for Playback {
    fn default() -> Self {
        Self {
            frame: 0,
            playing: false,
            speed: 1.0,
            accumulated_s: 0.0,
            loop_range: None,
        }
    }
}

/// The speeds offered.
pub const SPEEDS: [f32; 5] = [0.1, 0.25, 0.5, 1.0, 2.0];

impl Playback {
    /// Back to the start of a newly opened take (speed kept).
    pub fn rewind(&mut self) {
        *self = Self {
            speed: self.speed,
            ..Self::default()
        };
    }

    /// Plays or pauses.
    pub fn toggle(&mut self) {
        self.playing = !self.playing;
    }

    /// Puts the playhead on `frame`, within a take of `frames` frames.
    pub fn seek(&mut self, frame: usize, frames: usize) {
        self.frame = frame.min(frames.saturating_sub(1));
    }

    /// Moves the playhead by `delta` frames, stopping at the take's ends.
    pub fn step(&mut self, delta: isize, frames: usize) {
        self.seek(self.frame.saturating_add_signed(delta), frames);
    }

    /// Plays `dt_s` seconds of a take of `frames` frames of `frame_time_s` each (at the
    /// playback speed, wrapping inside the loop range or the take); true when it played.
    pub fn advance(&mut self, dt_s: f64, frame_time_s: f64, frames: usize) -> bool {
        if !self.playing || frames == 0 || frame_time_s <= 0.0 {
            return false;
        }
        self.accumulated_s += dt_s * f64::from(self.speed);
        let (lo, hi) = self.loop_range.unwrap_or((0, frames - 1));
        let (lo, hi) = (
            lo.min(frames - 1),
            hi.min(frames - 1).max(lo.min(frames - 1)),
        );
        while self.accumulated_s >= frame_time_s {
            self.accumulated_s -= frame_time_s;
            self.frame += 1;
            if self.frame > hi || self.frame < lo {
                self.frame = lo;
            }
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::Playback;

    const DT: f64 = 1.0 / 60.0;

    #[test]
    fn playing_turns_time_into_frames_at_the_speed() {
        let mut p = Playback {
            playing: true,
            speed: 0.5,
            ..Playback::default()
        };
        // 0.1 s at half speed is 0.05 s: 3 frames at 60 Hz (with a little time to spare).
        assert!(p.advance(0.1 + 1e-9, DT, 100));
        assert_eq!(p.frame, 3);
        // Paused, nothing moves.
        p.toggle();
        assert!(!p.advance(1.0, DT, 100));
        assert_eq!(p.frame, 3);
    }

    #[test]
    fn playback_wraps_inside_the_loop_and_at_the_end() {
        let mut p = Playback {
            playing: true,
            frame: 98,
            ..Playback::default()
        };
        p.advance(3.0 * DT + 1e-9, DT, 100);
        // 99, then past the end back to 0, then 1.
        assert_eq!(p.frame, 1);
        p.loop_range = Some((10, 12));
        p.advance(DT + 1e-9, DT, 100);
        assert_eq!(p.frame, 10, "a playhead outside the loop jumps into it");
        p.advance(3.0 * DT + 1e-9, DT, 100);
        assert_eq!(p.frame, 10, "11, 12, then back to 10");
    }

    #[test]
    fn steps_and_seeks_stay_inside_the_take() {
        let mut p = Playback::default();
        p.step(-1, 50);
        assert_eq!(p.frame, 0);
        p.step(5, 50);
        assert_eq!(p.frame, 5);
        p.seek(500, 50);
        assert_eq!(p.frame, 49);
        p.step(1, 50);
        assert_eq!(p.frame, 49);
        p.seek(3, 0);
        assert_eq!(p.frame, 0);
        p.speed = 2.0;
        p.frame = 7;
        p.loop_range = Some((1, 2));
        p.rewind();
        assert_eq!(
            p,
            Playback {
                speed: 2.0,
                ..Playback::default()
            }
        );
    }
}
