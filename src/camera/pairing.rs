//! Pairing colour with depth by timestamp. On the Astra Pro, colour is a separate UVC camera, so
//! OpenNI2's depth/colour sync cannot group them; each depth frame takes the colour frame
//! nearest in time within a window, or none (depth alone is always usable). Pure: timestamps in,
//! choices out, so it is tested without a camera.

use std::collections::VecDeque;

/// Holds recent colour frames and hands each depth frame its nearest one.
#[derive(Debug)]
pub struct Pairer<T> {
    /// Largest |t_colour − t_depth| accepted, µs.
    window_us: u64,
    /// Colour frames by increasing timestamp.
    pending: VecDeque<(u64, T)>,
    /// Most colour frames kept while waiting for depth.
    capacity: usize,
}

impl<T> Pairer<T> {
    /// A pairer accepting colour within `window_us` of a depth frame, keeping at most
    /// `capacity` colour frames.
    pub fn new(window_us: u64, capacity: usize) -> Self {
        Self {
            window_us,
            pending: VecDeque::new(),
            capacity: capacity.max(1),
        }
    }

    /// Adds a colour frame taken at `timestamp_us` (on the depth clock). Out-of-order frames
    /// are dropped; when full, the oldest goes.
    pub fn push_color(&mut self, timestamp_us: u64, frame: T) {
        if self.pending.back().is_some_and(|(t, _)| *t >= timestamp_us) {
            return;
        }
        if self.pending.len() == self.capacity {
            self.pending.pop_front();
        }
        self.pending.push_back((timestamp_us, frame));
    }

    /// The colour frame nearest to a depth frame at `depth_us`, within the window; it and
    /// every older colour frame leave the buffer (a colour frame pairs at most once).
    /// Colour that may still suit a later depth frame stays.
    pub fn pair(&mut self, depth_us: u64) -> Option<T> {
        let best = self
            .pending
            .iter()
            .enumerate()
            .map(|(i, (t, _))| (i, t.abs_diff(depth_us)))
            .min_by_key(|&(_, d)| d)
            .filter(|&(_, d)| d <= self.window_us)
            .map(|(i, _)| i);
        match best {
            Some(i) => {
                let mut taken = None;
                for _ in 0..=i {
                    taken = self.pending.pop_front();
                }
                taken.map(|(_, frame)| frame)
            }
            None => {
                // Colour too old for this depth frame is too old for every later one.
                while self
                    .pending
                    .front()
                    .is_some_and(|(t, _)| *t + self.window_us < depth_us)
                {
                    self.pending.pop_front();
                }
                None
            }
        }
    }

    /// Colour frames waiting.
    pub fn pending(&self) -> usize {
        self.pending.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_depth_frame_gets_the_nearest_colour_in_the_window() {
        let mut pairer = Pairer::new(10_000, 8);
        // Colour at 30 fps with an 8 ms phase against depth at 30 fps.
        for k in 0..5u64 {
            pairer.push_color(8_000 + k * 33_333, k);
        }
        assert_eq!(pairer.pair(0), Some(0), "8 ms away, inside 10 ms");
        assert_eq!(pairer.pair(33_333), Some(1));
        // A depth frame with no colour near it (a dropped colour frame) gets none.
        assert_eq!(pairer.pair(52_000), None);
        assert_eq!(
            pairer.pair(100_000),
            Some(3),
            "colour 2 (74.7 ms) is 25 ms away"
        );
        assert_eq!(pairer.pending(), 1);
    }

    #[test]
    fn colour_pairs_once_and_stale_colour_is_dropped() {
        let mut pairer = Pairer::new(5_000, 3);
        pairer.push_color(1_000, "a");
        pairer.push_color(900, "out of order");
        assert_eq!(pairer.pending(), 1);
        assert_eq!(pairer.pair(1_500), Some("a"));
        assert_eq!(pairer.pair(1_600), None, "already used");
        for (t, f) in [(10_000, "b"), (20_000, "c"), (30_000, "d"), (40_000, "e")] {
            pairer.push_color(t, f);
        }
        assert_eq!(pairer.pending(), 3, "capacity keeps the newest");
        assert_eq!(pairer.pair(100_000), None);
        assert_eq!(pairer.pending(), 0, "all too old for any later depth");
        // Depth alone: no colour at all is fine.
        assert_eq!(Pairer::<u8>::new(5_000, 4).pair(0), None);
    }
}
