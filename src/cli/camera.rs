//! `treadgauge devices` (what OpenNI2 sees) and `treadgauge record` (a device, `Dummy` or an
//! `.oni` file into the recording format).

use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{Context, bail};

use crate::camera::live::{Connector, OpenNiConnector};
use crate::camera::openni::{Abi, OpenNi, VideoMode};
use crate::frame::Intrinsics;
use crate::recording::{
    DepthModel, DeviceInfo, Manifest, PngCompression, RecordingWriter, WriterOptions,
};

/// Where OpenNI2 comes from.
#[derive(Debug, Clone, clap::Args)]
pub struct LibraryArgs {
    /// The OpenNI2 library: Debian's by default, or the libOpenNI2.so of Orbbec's SDK.
    #[arg(long, default_value = openni2_sys::DEBIAN_LIBRARY)]
    pub library: PathBuf,
    /// The library's struct layout.
    #[arg(long, value_enum, default_value = "debian")]
    pub abi: AbiArg,
}

/// `--abi`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum AbiArg {
    /// Debian's OpenNI2 2.2.
    Debian,
    /// Orbbec's OpenNI2 SDK.
    Orbbec,
}

impl From<AbiArg> for Abi {
    fn from(arg: AbiArg) -> Self {
        match arg {
            AbiArg::Debian => Abi::Debian,
            AbiArg::Orbbec => Abi::Orbbec,
        }
    }
}

/// Options of `treadgauge devices`.
#[derive(Debug, Clone, clap::Args)]
pub struct DevicesOptions {
    /// The library.
    #[command(flatten)]
    pub library: LibraryArgs,
    /// Also open this URI (such as `Dummy` or an `.oni` file, which are not listed) and show it.
    #[arg(long)]
    pub open: Option<String>,
    /// One JSON object per device.
    #[arg(long)]
    pub json: bool,
}

/// One device's description.
#[derive(Debug, Clone, serde::Serialize)]
pub struct DeviceReport {
    /// What the library says.
    #[serde(flatten)]
    pub info: crate::camera::openni::DeviceInfo,
    /// Its depth modes.
    pub depth_modes: Vec<VideoMode>,
}

/// Lists devices (and the `--open` one) with their depth modes.
pub fn devices(options: &DevicesOptions) -> anyhow::Result<(Vec<DeviceReport>, String)> {
    let openni = OpenNi::load(&options.library.library, options.library.abi.into())?;
    let mut uris: Vec<String> = openni.devices()?.into_iter().map(|d| d.uri).collect();
    uris.extend(options.open.clone());
    let mut reports = Vec::new();
    for uri in &uris {
        let device = openni
            .open(uri)
            .with_context(|| format!("opening `{uri}`"))?;
        let mut info = device.info()?;
        if info.uri.is_empty() {
            info.uri.clone_from(uri);
        }
        reports.push(DeviceReport {
            info,
            depth_modes: device.depth_modes(),
        });
    }
    let mut text = String::new();
    if reports.is_empty() {
        let _ = writeln!(
            text,
            "no OpenNI2 devices found via {} (an Astra Pro needs Orbbec's SDK as --library)",
            openni.library()
        );
    }
    for r in &reports {
        let _ = writeln!(
            text,
            "{}: {} {} (USB {:04x}:{:04x})",
            r.info.uri, r.info.vendor, r.info.name, r.info.usb_vendor_id, r.info.usb_product_id
        );
        for m in &r.depth_modes {
            let _ = writeln!(
                text,
                "  depth {}x{} @ {} fps, {}",
                m.width,
                m.height,
                m.fps,
                if m.unit_mm == 0.1 { "100 µm" } else { "1 mm" }
            );
        }
    }
    Ok((reports, text))
}

/// Options of `treadgauge record`.
#[derive(Debug, Clone, clap::Args)]
pub struct RecordOptions {
    /// The library.
    #[command(flatten)]
    pub library: LibraryArgs,
    /// Device URI: a listed device, `Dummy`, or an `.oni` file (played through OpenNI2's file
    /// driver); empty for any device.
    #[arg(long, default_value = "")]
    pub device: String,
    /// Stop after this many frames.
    #[arg(long, required_unless_present = "seconds")]
    pub frames: Option<u64>,
    /// Stop after this many seconds.
    #[arg(long)]
    pub seconds: Option<f64>,
    /// Depth mode `WIDTHxHEIGHT` (the device's modes are listed by `devices`); default: the
    /// device's current mode.
    #[arg(long)]
    pub mode: Option<String>,
    /// Frame rate of the mode.
    #[arg(long, default_value_t = 30)]
    pub fps: u32,
    /// Depth unit: 1 mm or 0.1 mm counts.
    #[arg(long, default_value_t = 1.0)]
    pub unit_mm: f64,
    /// Horizontal field of view for the manifest's pinhole model, degrees (Astra: 58.4); a
    /// calibration file replaces it at measuring time.
    #[arg(long, default_value_t = crate::camera::ASTRA_HFOV_DEG)]
    pub hfov_deg: f64,
    /// Replace an existing recording in OUT.
    #[arg(long)]
    pub force: bool,
    /// The recording directory to write.
    pub out: PathBuf,
}

fn parse_mode(text: &str, fps: u32, unit_mm: f64) -> anyhow::Result<VideoMode> {
    let (w, h) = text
        .split_once(['x', 'X'])
        .and_then(|(w, h)| Some((w.parse().ok()?, h.parse().ok()?)))
        .with_context(|| format!("--mode `{text}` is not WIDTHxHEIGHT"))?;
    Ok(VideoMode {
        width: w,
        height: h,
        fps,
        unit_mm,
    })
}

/// Records frames from a device into a recording; returns frames written and a summary.
pub fn record(options: &RecordOptions) -> anyhow::Result<(u64, String)> {
    if options.unit_mm != 1.0 && options.unit_mm != 0.1 {
        bail!("--unit-mm must be 1 or 0.1");
    }
    let mode = options
        .mode
        .as_deref()
        .map(|m| parse_mode(m, options.fps, options.unit_mm))
        .transpose()?;
    let openni = OpenNi::load(&options.library.library, options.library.abi.into())?;
    let mut connector = OpenNiConnector {
        openni,
        uri: options.device.clone(),
        mode,
        registration: true,
        mirror: false,
        file_repeat: false,
        color: None,
    };
    let is_file = connector.is_file();
    let mut reader = connector.connect().with_context(|| connector.describe())?;
    let limit = options.frames.unwrap_or(u64::MAX);
    let deadline = options
        .seconds
        .map(|s| Instant::now() + Duration::from_secs_f64(s.max(0.0)));
    let mut writer: Option<RecordingWriter> = None;
    let mut first_timestamp = None;
    let mut stalled_since: Option<Instant> = None;
    while writer.as_ref().map_or(0, RecordingWriter::frame_count) < limit
        && deadline.is_none_or(|d| Instant::now() < d)
    {
        let Some(captured) = reader.read(Duration::from_millis(500))? else {
            if is_file {
                break; // the end of an .oni file is a timeout
            }
            let since = *stalled_since.get_or_insert_with(Instant::now);
            if since.elapsed() > Duration::from_secs(5) {
                bail!("{}: no frame for 5 s", connector.describe());
            }
            continue;
        };
        stalled_since = None;
        let mut depth = captured.depth;
        let t0 = *first_timestamp.get_or_insert(depth.timestamp_us);
        depth.timestamp_us = depth.timestamp_us.saturating_sub(t0);
        if writer.is_none() {
            let intrinsics =
                Intrinsics::from_horizontal_fov(depth.width, depth.height, options.hfov_deg);
            let manifest = Manifest::new(
                DeviceInfo {
                    model: if options.device.is_empty() {
                        "OpenNI2 device".to_owned()
                    } else {
                        format!("OpenNI2 {}", options.device)
                    },
                    serial: String::new(),
                    created: jiff::Timestamp::now()
                        .strftime("%Y-%m-%dT%H:%M:%SZ")
                        .to_string()
                        .parse()
                        .ok(),
                },
                DepthModel::from_intrinsics(&intrinsics, depth.unit_mm),
            );
            writer = Some(RecordingWriter::create(
                &options.out,
                &manifest,
                &[],
                WriterOptions {
                    overwrite: options.force,
                    compression: PngCompression::Balanced,
                },
            )?);
        }
        if let Some(w) = writer.as_mut() {
            w.write_frame(&depth, None, &[])?;
        }
    }
    let Some(writer) = writer else {
        bail!("{}: no frames arrived", connector.describe());
    };
    let count = writer.frame_count();
    let dir = writer.finish()?;
    Ok((
        count,
        format!(
            "wrote {count} frames from {} to {}",
            connector.describe(),
            dir.display()
        ),
    ))
}
