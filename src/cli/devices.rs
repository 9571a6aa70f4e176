//! `treadgauge devices`: what OpenNI2 sees, each device with its depth modes, as text or JSON
//! lines. Also home of the `--library`/`--abi` options `record` shares.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::Context;

use crate::camera::openni::{Abi, OpenNi, VideoMode};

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

/// Lists the devices and prints them.
pub fn run(options: &DevicesOptions) -> anyhow::Result<()> {
    let (reports, text) = devices(options)?;
    if options.json {
        for report in &reports {
            println!("{}", serde_json::to_string(report)?);
        }
    } else {
        print!("{text}");
    }
    Ok(())
}
