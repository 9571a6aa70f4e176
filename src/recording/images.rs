//! Image files of a recording: 16-bit depth PNGs (decoded strictly with `png`, so a wrong bit
//! depth or colour type is an error, never a silent conversion) and 8-bit colour PNG/JPEG.

use std::fs::File;
use std::io::{BufReader, BufWriter, Cursor};
use std::path::Path;

use super::RecordingError;
use crate::frame::ColorFrame;

/// How hard the writer compresses depth PNGs: synth and record trade size against speed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PngCompression {
    /// Fast, larger files: live recording at frame rate.
    Fast,
    /// Smaller files for archives and bundled recordings.
    #[default]
    Balanced,
    /// Smallest files, slow.
    High,
}

impl PngCompression {
    fn to_png(self) -> png::Compression {
        match self {
            Self::Fast => png::Compression::Fast,
            Self::Balanced => png::Compression::Balanced,
            Self::High => png::Compression::High,
        }
    }
}

/// Reads a 16-bit single-channel PNG into depth counts and checks its size.
pub fn read_depth_png(path: &Path, width: u32, height: u32) -> Result<Vec<u16>, RecordingError> {
    let file = File::open(path).map_err(|e| RecordingError::io(path, e))?;
    decode_depth_png(BufReader::new(file), path, width, height)
}

/// Decodes depth PNG bytes; `path` only names the source in errors.
pub fn decode_depth_bytes(
    bytes: &[u8],
    path: &Path,
    width: u32,
    height: u32,
) -> Result<Vec<u16>, RecordingError> {
    decode_depth_png(Cursor::new(bytes), path, width, height)
}

fn decode_depth_png<R: std::io::BufRead + std::io::Seek>(
    source: R,
    path: &Path,
    width: u32,
    height: u32,
) -> Result<Vec<u16>, RecordingError> {
    let decode_error = |err: png::DecodingError| RecordingError::ImageDecode {
        path: path.to_owned(),
        message: err.to_string(),
    };
    let mut decoder = png::Decoder::new(source);
    decoder.set_transformations(png::Transformations::IDENTITY);
    let mut reader = decoder.read_info().map_err(decode_error)?;
    let info = reader.info();
    let (color_type, bit_depth) = (info.color_type, info.bit_depth);
    if color_type != png::ColorType::Grayscale || bit_depth != png::BitDepth::Sixteen {
        return Err(RecordingError::ImageFormat {
            path: path.to_owned(),
            expected: "a 16-bit single-channel (greyscale) PNG".to_owned(),
            found: format!("{}-bit {:?}", bit_depth as u8, color_type),
        });
    }
    if (info.width, info.height) != (width, height) {
        return Err(RecordingError::ImageSize {
            path: path.to_owned(),
            expected_width: width,
            expected_height: height,
            found_width: info.width,
            found_height: info.height,
        });
    }
    let size = reader
        .output_buffer_size()
        .ok_or_else(|| RecordingError::ImageDecode {
            path: path.to_owned(),
            message: "image too large for memory".to_owned(),
        })?;
    let mut bytes = vec![0u8; size];
    reader.next_frame(&mut bytes).map_err(decode_error)?;
    Ok(bytes
        .chunks_exact(2)
        .map(|pair| u16::from_be_bytes([pair[0], pair[1]]))
        .collect())
}

/// Writes depth counts as a 16-bit greyscale PNG.
pub fn write_depth_png(
    path: &Path,
    width: u32,
    height: u32,
    data: &[u16],
    compression: PngCompression,
) -> Result<(), RecordingError> {
    if data.len() != width as usize * height as usize {
        return Err(RecordingError::Write {
            path: path.to_owned(),
            message: format!(
                "depth buffer holds {} values, a {width}×{height} image needs {}",
                data.len(),
                width as usize * height as usize
            ),
        });
    }
    let bytes: Vec<u8> = data.iter().flat_map(|d| d.to_be_bytes()).collect();
    write_png(
        path,
        width,
        height,
        png::ColorType::Grayscale,
        png::BitDepth::Sixteen,
        &bytes,
        compression,
    )
}

/// Writes an 8-bit RGB PNG (colour frames, previews, reports).
pub fn write_rgb_png(
    path: &Path,
    width: u32,
    height: u32,
    rgb: &[u8],
    compression: PngCompression,
) -> Result<(), RecordingError> {
    if rgb.len() != width as usize * height as usize * 3 {
        return Err(RecordingError::Write {
            path: path.to_owned(),
            message: format!(
                "RGB buffer holds {} bytes, a {width}×{height} image needs {}",
                rgb.len(),
                width as usize * height as usize * 3
            ),
        });
    }
    write_png(
        path,
        width,
        height,
        png::ColorType::Rgb,
        png::BitDepth::Eight,
        rgb,
        compression,
    )
}

fn write_png(
    path: &Path,
    width: u32,
    height: u32,
    color: png::ColorType,
    depth: png::BitDepth,
    bytes: &[u8],
    compression: PngCompression,
) -> Result<(), RecordingError> {
    let file = File::create(path).map_err(|e| RecordingError::io(path, e))?;
    let encode_error = |err: png::EncodingError| RecordingError::Write {
        path: path.to_owned(),
        message: err.to_string(),
    };
    let mut encoder = png::Encoder::new(BufWriter::new(file), width, height);
    encoder.set_color(color);
    encoder.set_depth(depth);
    encoder.set_compression(compression.to_png());
    let mut writer = encoder.write_header().map_err(encode_error)?;
    writer.write_image_data(bytes).map_err(encode_error)?;
    writer.finish().map_err(encode_error)
}

/// Reads a colour image (8-bit RGB PNG or JPEG) and checks its size.
pub fn read_color_image(
    path: &Path,
    width: u32,
    height: u32,
) -> Result<ColorFrame, RecordingError> {
    let reader = image::ImageReader::open(path)
        .map_err(|e| RecordingError::io(path, e))?
        .with_guessed_format()
        .map_err(|e| RecordingError::io(path, e))?;
    let decoded = reader.decode().map_err(|err| RecordingError::ImageDecode {
        path: path.to_owned(),
        message: err.to_string(),
    })?;
    let found = decoded.color();
    if !matches!(
        found,
        image::ColorType::Rgb8 | image::ColorType::L8 | image::ColorType::Rgba8
    ) {
        return Err(RecordingError::ImageFormat {
            path: path.to_owned(),
            expected: "an 8-bit RGB PNG or JPEG".to_owned(),
            found: format!("{found:?}"),
        });
    }
    if (decoded.width(), decoded.height()) != (width, height) {
        return Err(RecordingError::ImageSize {
            path: path.to_owned(),
            expected_width: width,
            expected_height: height,
            found_width: decoded.width(),
            found_height: decoded.height(),
        });
    }
    ColorFrame::new(width, height, decoded.into_rgb8().into_raw()).map_err(|err| {
        RecordingError::ImageFormat {
            path: path.to_owned(),
            expected: format!("{} RGB bytes", err.expected),
            found: format!("{} bytes", err.found),
        }
    })
}
