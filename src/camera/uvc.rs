//! The Astra Pro's colour camera: a separate UVC device (USB 2bc5:0501) streaming MJPEG, read
//! through V4L2 with the `linuxvideo` crate on a thread of its own. Each frame is decoded and
//! stamped with the host's monotonic clock on arrival, and waits in a [`Pairer`] for the depth
//! frame nearest in time (depth frames are stamped with the same clock when they are read).
//!
//! No UVC camera exists on the machines here: the capture loop is untested; MJPEG decoding and
//! the pairing are tested, and opening a missing or non-video device gives its error.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, OnceLock, mpsc};
use std::time::{Duration, Instant};

use linuxvideo::format::{PixFormat, PixelFormat};
use linuxvideo::{BufType, Device};

use super::pairing::Pairer;
use crate::frame::ColorFrame;

/// Microseconds on the host's monotonic clock since the first call in this process; depth and
/// colour frames are paired on it.
pub fn host_us() -> u64 {
    static EPOCH: OnceLock<Instant> = OnceLock::new();
    EPOCH.get_or_init(Instant::now).elapsed().as_micros() as u64
}

/// Why the colour camera cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum UvcError {
    /// Opening or configuring the device failed.
    #[error("colour camera {}: {cause}", path.display())]
    Device {
        /// The device node.
        path: PathBuf,
        cause: std::io::Error,
    },
    /// The device offers no MJPEG.
    #[error("colour camera {}: no MJPEG format (it offers {formats})", path.display())]
    NoMjpeg {
        /// The device node.
        path: PathBuf,
        /// What it offers.
        formats: String,
    },
    /// A frame is not a decodable JPEG.
    #[error("colour frame: {0}")]
    Decode(String),
}

/// Whether a JPEG defines its Huffman tables (a DHT segment before the scan). UVC cameras often
/// leave them out of MJPEG frames and rely on the standard tables.
fn has_huffman_tables(bytes: &[u8]) -> bool {
    let mut at = 2; // after SOI
    while at + 4 <= bytes.len() && bytes[at] == 0xFF {
        let marker = bytes[at + 1];
        if marker == 0xC4 {
            return true;
        }
        if marker == 0xDA {
            return false; // start of scan: no table came before it
        }
        let length = usize::from(u16::from_be_bytes([bytes[at + 2], bytes[at + 3]]));
        at += 2 + length;
    }
    false
}

/// The frame with an `AVI1` APP0 segment after SOI when it lacks Huffman tables: the JPEG
/// decoder (zune-jpeg, behind `image`) then uses the standard MJPEG tables, as players do.
fn with_standard_tables(bytes: &[u8]) -> std::borrow::Cow<'_, [u8]> {
    if bytes.len() < 4 || bytes[..2] != [0xFF, 0xD8] || has_huffman_tables(bytes) {
        return std::borrow::Cow::Borrowed(bytes);
    }
    let mut patched = Vec::with_capacity(bytes.len() + 18);
    patched.extend_from_slice(&bytes[..2]);
    patched.extend_from_slice(&[0xFF, 0xE0, 0x00, 0x10]);
    patched.extend_from_slice(b"AVI1\0");
    patched.extend_from_slice(&[0; 9]);
    patched.extend_from_slice(&bytes[2..]);
    std::borrow::Cow::Owned(patched)
}

/// Decodes one MJPEG frame to RGB, with the standard Huffman tables where the frame has none.
pub fn decode_mjpeg(bytes: &[u8]) -> Result<ColorFrame, UvcError> {
    let bytes = with_standard_tables(bytes);
    let image = image::load_from_memory_with_format(&bytes, image::ImageFormat::Jpeg)
        .map_err(|err| UvcError::Decode(err.to_string()))?
        .to_rgb8();
    ColorFrame::new(image.width(), image.height(), image.into_raw())
        .map_err(|err| UvcError::Decode(err.to_string()))
}

/// A running colour capture.
pub struct UvcColor {
    /// Colour frames waiting for their depth frame.
    pairer: Arc<Mutex<Pairer<ColorFrame>>>,
    /// Asks the capture thread to end.
    stop: Arc<AtomicBool>,
    /// The capture thread.
    thread: Option<std::thread::JoinHandle<()>>,
}

impl UvcColor {
    /// Opens `path` (such as `/dev/video2`), asks for MJPEG at `width × height`, and starts
    /// capturing; pairs within `window_us`. Errors in opening are returned; errors later are
    /// logged, and pairing then finds no colour.
    pub fn start(path: &Path, width: u32, height: u32, window_us: u64) -> Result<Self, UvcError> {
        let pairer = Arc::new(Mutex::new(Pairer::new(window_us, 8)));
        let stop = Arc::new(AtomicBool::new(false));
        let (opened_tx, opened_rx) = mpsc::channel();
        let thread = {
            let (pairer, stop, node) = (pairer.clone(), stop.clone(), path.to_owned());
            std::thread::Builder::new()
                .name("colour".into())
                .spawn(move || capture(&node, width, height, &pairer, &stop, &opened_tx))
                .map_err(|source| UvcError::Device {
                    path: path.to_owned(),
                    cause: source,
                })?
        };
        match opened_rx.recv() {
            Ok(Ok(())) => Ok(Self {
                pairer,
                stop,
                thread: Some(thread),
            }),
            Ok(Err(err)) => {
                let _ = thread.join();
                Err(err)
            }
            Err(_) => {
                let _ = thread.join();
                Err(UvcError::Device {
                    path: path.to_owned(),
                    cause: std::io::Error::other("the capture thread ended before opening"),
                })
            }
        }
    }

    /// The colour frame for a depth frame read at `host_us`, if one is near enough.
    pub fn pair(&self, host_us: u64) -> Option<ColorFrame> {
        self.pairer
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .pair(host_us)
    }
}

impl Drop for UvcColor {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

fn capture(
    path: &Path,
    width: u32,
    height: u32,
    pairer: &Mutex<Pairer<ColorFrame>>,
    stop: &AtomicBool,
    opened: &mpsc::Sender<Result<(), UvcError>>,
) {
    let device_error = |source| UvcError::Device {
        path: path.to_owned(),
        cause: source,
    };
    let stream = (|| {
        let device = Device::open(path).map_err(device_error)?;
        let formats: Vec<PixelFormat> = device
            .formats(BufType::VIDEO_CAPTURE)
            .map(|f| f.map(|f| f.pixel_format()))
            .collect::<Result<_, _>>()
            .map_err(device_error)?;
        if !formats.contains(&PixelFormat::MJPG) {
            return Err(UvcError::NoMjpeg {
                path: path.to_owned(),
                formats: format!("{formats:?}"),
            });
        }
        device
            .video_capture(PixFormat::new(width, height, PixelFormat::MJPG))
            .and_then(|capture| capture.into_stream())
            .map_err(device_error)
    })();
    let mut stream = match stream {
        Ok(stream) => {
            let _ = opened.send(Ok(()));
            stream
        }
        Err(err) => {
            let _ = opened.send(Err(err));
            return;
        }
    };
    while !stop.load(Ordering::SeqCst) {
        match stream.will_block() {
            Ok(true) => {
                std::thread::sleep(Duration::from_millis(2));
                continue;
            }
            Ok(false) => {}
            Err(err) => {
                tracing::error!(device = %path.display(), error = %err, "colour camera lost");
                return;
            }
        }
        let arrived = host_us();
        match stream.dequeue(|buf| Ok(buf.to_vec())) {
            Ok(bytes) => match decode_mjpeg(&bytes) {
                Ok(frame) => pairer
                    .lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .push_color(arrived, frame),
                Err(err) => {
                    tracing::warn!(device = %path.display(), error = %err, "colour frame skipped")
                }
            },
            Err(err) => {
                tracing::error!(device = %path.display(), error = %err, "colour camera lost");
                return;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_mjpeg_frame_decodes_and_garbage_is_refused() {
        let (w, h) = (64u32, 48u32);
        let source = image::RgbImage::from_fn(w, h, |x, _| image::Rgb([(x * 4) as u8, 128, 30]));
        let mut jpeg = Vec::new();
        image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, 95)
            .encode_image(&source)
            .expect("encodes");
        let frame = decode_mjpeg(&jpeg).expect("decodes");
        assert_eq!(
            (frame.width(), frame.height(), frame.rgb().len()),
            (w, h, (w * h * 3) as usize)
        );
        let px = &frame.rgb()[(10 * w as usize + 40) * 3..][..3];
        assert!((i32::from(px[0]) - 160).abs() < 8 && (i32::from(px[1]) - 128).abs() < 8);
        assert!(decode_mjpeg(&jpeg[..jpeg.len() / 3]).is_err());
        assert!(decode_mjpeg(b"not a jpeg").is_err());

        // The same frame as a UVC camera may send it: without its DHT segments.
        let mut stripped = jpeg[..2].to_vec();
        let mut at = 2;
        while at + 4 <= jpeg.len() && jpeg[at] == 0xFF && jpeg[at + 1] != 0xDA {
            let length = usize::from(u16::from_be_bytes([jpeg[at + 2], jpeg[at + 3]]));
            if jpeg[at + 1] != 0xC4 {
                stripped.extend_from_slice(&jpeg[at..at + 2 + length]);
            }
            at += 2 + length;
        }
        stripped.extend_from_slice(&jpeg[at..]);
        assert!(has_huffman_tables(&jpeg) && !has_huffman_tables(&stripped));
        assert!(
            image::load_from_memory_with_format(&stripped, image::ImageFormat::Jpeg).is_err(),
            "the decoder alone cannot read it"
        );
        let restored = decode_mjpeg(&stripped).expect("decodes with the standard tables");
        assert_eq!(restored, frame, "the encoder used the standard tables too");
    }

    #[test]
    fn a_missing_or_non_video_device_is_named() {
        let err = UvcColor::start(Path::new("/dev/nonexistent-video9"), 640, 480, 20_000)
            .err()
            .expect("no such device");
        assert!(err.to_string().contains("/dev/nonexistent-video9"), "{err}");
        let err = UvcColor::start(Path::new("/dev/null"), 640, 480, 20_000)
            .err()
            .expect("not a video device");
        assert!(err.to_string().contains("/dev/null"), "{err}");
    }
}
