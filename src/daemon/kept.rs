//! The recent frames a piece's verdict may rest on, kept by the worker so that the last piece
//! can be shown and its evidence written after the verdict is out. A verdict rests on one of
//! the piece's whole-in-view frames (the one nearest the median length) or, for a piece never
//! seen whole, on the last frame it was seen in; so two bounded rings: the frames measured
//! whole, up to [`WHOLE_BYTES`] and [`WHOLE_FRAMES`], and the last few frames that showed a
//! piece only in part (enough to outlast the tracker's `lost_frames`).
//!
//! Frames are moved in, not copied: keeping one costs its depth image (2 bytes a pixel), which
//! the frame owned already. The shared handle a frame is kept in is reused from a frame that
//! left the rings when no view still holds that one, so keeping allocates nothing in the
//! steady state.

use std::collections::VecDeque;
use std::sync::Arc;

use crate::frame::DepthFrame;
use crate::measure::Measurement;

/// Bytes of depth images the whole-in-view ring holds at most: 81 frames at 640×480, 19 at
/// 1280×1024.
pub const WHOLE_BYTES: usize = 48 << 20;
/// Frames the whole-in-view ring holds at most (below the byte cap at 640×480: 36 MiB).
pub const WHOLE_FRAMES: usize = 60;

/// A kept frame and its measurement.
#[derive(Debug, Clone)]
pub struct KeptFrame {
    /// The depth image.
    pub frame: Arc<DepthFrame>,
    /// Its measurement, as the worker made it.
    pub measurement: Measurement,
}

/// The two rings.
#[derive(Debug)]
pub struct FrameRing {
    /// Frames measured whole, oldest first.
    whole: VecDeque<KeptFrame>,
    /// Their depth bytes.
    whole_bytes: usize,
    /// Frames that showed a piece in part, oldest first.
    partial: VecDeque<KeptFrame>,
    /// How many of those to keep.
    partial_frames: usize,
    /// The handle of the last frame to leave the rings, held by nothing else, for the next
    /// frame kept.
    spare: Option<Arc<DepthFrame>>,
}

impl FrameRing {
    /// Empty rings; `lost_frames` is the tracker's (a piece seen last in part is published
    /// that many frames later).
    pub fn new(lost_frames: u32) -> Self {
        Self {
            whole: VecDeque::new(),
            whole_bytes: 0,
            partial: VecDeque::new(),
            partial_frames: lost_frames as usize + 3,
            spare: None,
        }
    }

    /// Keeps `frame` if a verdict may rest on it (a piece in view); frames without one are
    /// dropped here.
    pub fn keep(&mut self, frame: DepthFrame, measurement: Measurement) {
        if !measurement.valid && measurement.pieces_in_view == 0 {
            return;
        }
        let kept = KeptFrame {
            frame: self.handle_for(frame),
            measurement,
        };
        if kept.measurement.valid {
            self.whole_bytes += bytes(&kept.frame);
            self.whole.push_back(kept);
            while self.whole.len() > WHOLE_FRAMES
                || (self.whole_bytes > WHOLE_BYTES && self.whole.len() > 1)
            {
                if let Some(old) = self.whole.pop_front() {
                    self.whole_bytes -= bytes(&old.frame);
                    self.recycle(old);
                }
            }
        } else {
            self.partial.push_back(kept);
            while self.partial.len() > self.partial_frames {
                if let Some(old) = self.partial.pop_front() {
                    self.recycle(old);
                }
            }
        }
    }

    /// `frame` behind a shared handle: the spare one when there is one, else a new one.
    fn handle_for(&mut self, frame: DepthFrame) -> Arc<DepthFrame> {
        match self.spare.take() {
            Some(mut handle) => match Arc::get_mut(&mut handle) {
                Some(slot) => {
                    *slot = frame;
                    handle
                }
                None => Arc::new(frame),
            },
            None => Arc::new(frame),
        }
    }

    /// Keeps the handle of a frame leaving the rings for the next frame, unless a view holds it.
    fn recycle(&mut self, mut old: KeptFrame) {
        if Arc::get_mut(&mut old.frame).is_some() {
            self.spare = Some(old.frame);
        }
    }

    /// The kept frame with this number, if still held.
    pub fn find(&self, frame_id: u64) -> Option<&KeptFrame> {
        self.whole
            .iter()
            .rev()
            .chain(self.partial.iter().rev())
            .find(|k| k.frame.index() == frame_id)
    }

    /// Frames held, whole-in-view and partial.
    #[cfg(test)]
    fn len(&self) -> (usize, usize) {
        (self.whole.len(), self.partial.len())
    }
}

fn bytes(frame: &DepthFrame) -> usize {
    std::mem::size_of_val(frame.data())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(index: u64, width: u32, height: u32) -> DepthFrame {
        let data = vec![700; (width * height) as usize];
        DepthFrame::new(width, height, 1.0, data, index, index * 100_000).expect("frame")
    }

    fn measurement(valid: bool, pieces_in_view: usize) -> Measurement {
        let intrinsics = crate::camera::Mode::Vga.intrinsics(58.4);
        let mut measurer =
            crate::measure::Measurer::new(&intrinsics, Default::default()).expect("measurer");
        let empty = measurer.measure(&frame(0, intrinsics.width, intrinsics.height));
        Measurement {
            valid,
            pieces_in_view,
            ..empty
        }
    }

    #[test]
    fn whole_frames_are_kept_to_the_caps_and_partial_ones_briefly() {
        let mut ring = FrameRing::new(2);
        for k in 0..100 {
            ring.keep(frame(k, 64, 48), measurement(true, 1));
        }
        assert_eq!(ring.len().0, WHOLE_FRAMES);
        assert!(ring.find(99).is_some() && ring.find(100 - WHOLE_FRAMES as u64 - 1).is_none());
        for k in 100..110 {
            ring.keep(frame(k, 64, 48), measurement(false, 1));
            ring.keep(frame(k + 1000, 64, 48), measurement(false, 0));
        }
        assert_eq!(
            ring.len(),
            (WHOLE_FRAMES, 5),
            "lost_frames + 3 partial ones"
        );
        assert!(ring.find(109).is_some() && ring.find(1109).is_none());
    }

    #[test]
    fn large_frames_are_capped_by_bytes() {
        let mut ring = FrameRing::new(2);
        for k in 0..30 {
            ring.keep(frame(k, 1280, 1024), measurement(true, 1));
        }
        assert_eq!(ring.len().0, WHOLE_BYTES / (1280 * 1024 * 2));
    }
}
