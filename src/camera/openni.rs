//! The safe face of OpenNI2: the only `unsafe` outside `openni2-sys`. It loads the library at
//! run time, keeps one initialised context for the process's life, and wraps devices, depth streams and
//! recorders in handles that close themselves on `Drop` (streams before their device, recorders
//! before their stream). Handles are neither `Send` nor `Sync`: they stay on the thread that
//! opened them. Every C status becomes a typed [`OpenNiError`] carrying the call, the
//! status and OpenNI's own message; frames are copied into owned buffers.
//!
//! Both Debian's `libOpenNI2.so.0` and Orbbec's SDK library are supported. They disagree on
//! `OniDeviceInfo` (772 vs 1028 bytes), so device information is read through oversized, aligned
//! buffers, only the common prefix (URI, vendor, name) is trusted, and arrays are walked with the
//! configured [`Abi`]'s stride.

#![allow(unsafe_code)]

use std::ffi::{CStr, CString, c_int, c_void};
use std::path::{Path, PathBuf};
use std::rc::Rc;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use openni2_sys as sys;

/// Which library's struct layout to expect.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Abi {
    /// Debian's OpenNI2 2.2 (`OniDeviceInfo` is 772 bytes).
    #[default]
    Debian,
    /// Orbbec's OpenNI2 SDK (`OniDeviceInfo` carries a serial: 1028 bytes).
    Orbbec,
}

impl Abi {
    fn device_info_size(self) -> usize {
        match self {
            Abi::Debian => std::mem::size_of::<sys::OniDeviceInfo>(),
            Abi::Orbbec => 1028,
        }
    }
}

/// Room for any library's `OniDeviceInfo`, aligned like it.
#[repr(C, align(8))]
struct DeviceInfoBuffer([u8; 2048]);

/// What can go wrong with OpenNI2.
#[derive(Debug, thiserror::Error)]
pub enum OpenNiError {
    /// The library could not be loaded (absent, or missing symbols).
    #[error(
        "cannot load OpenNI2 from `{tried}`: {reason}. Install Debian's OpenNI2 \
         (`apt-get install libopenni2-0`), or set [camera] library to the libOpenNI2.so of \
         Orbbec's OpenNI2 SDK (needed for an Astra Pro)"
    )]
    Library {
        /// The path or name given to the dynamic loader.
        tried: String,
        /// The loader's message.
        reason: String,
    },
    /// A call returned a failure status.
    #[error("{call}: {status_name} ({status}){}", if message.is_empty() { String::new() } else { format!(": {message}") })]
    Status {
        /// The C function.
        call: &'static str,
        /// The OniStatus value.
        status: u32,
        status_name: &'static str,
        /// `oniGetExtendedError()`, trimmed.
        message: String,
    },
    /// A string argument holds a NUL byte.
    #[error("{0}: contains a NUL byte")]
    Nul(String),
    /// The device has no depth sensor.
    #[error("the device has no depth sensor")]
    NoDepthSensor,
    /// A frame is not 16-bit depth or its buffer is smaller than its size says.
    #[error("unusable frame: {0}")]
    BadFrame(String),
}

fn status_name(status: u32) -> &'static str {
    match status {
        sys::ONI_STATUS_OK => "ONI_STATUS_OK",
        sys::ONI_STATUS_ERROR => "ONI_STATUS_ERROR",
        sys::ONI_STATUS_NOT_IMPLEMENTED => "ONI_STATUS_NOT_IMPLEMENTED",
        sys::ONI_STATUS_NOT_SUPPORTED => "ONI_STATUS_NOT_SUPPORTED",
        sys::ONI_STATUS_BAD_PARAMETER => "ONI_STATUS_BAD_PARAMETER",
        sys::ONI_STATUS_OUT_OF_FLOW => "ONI_STATUS_OUT_OF_FLOW",
        sys::ONI_STATUS_NO_DEVICE => "ONI_STATUS_NO_DEVICE",
        sys::ONI_STATUS_TIME_OUT => "ONI_STATUS_TIME_OUT",
        _ => "unknown status",
    }
}

/// The loaded library with its context initialised; shut down when the last user goes.
struct Context {
    /// Never unloaded: OpenNI2's drivers leave threads and exit handlers behind, and unmapping
    /// the library under them crashes the process at exit.
    api: std::mem::ManuallyDrop<sys::OpenNI2>,
    library: String,
}

impl Context {
    fn check(&self, call: &'static str, status: sys::OniStatus) -> Result<(), OpenNiError> {
        if status == sys::ONI_STATUS_OK {
            return Ok(());
        }
        // SAFETY: oniGetExtendedError returns a pointer to a static, NUL-terminated buffer
        // owned by the library (or null).
        let message = unsafe {
            let p = self.api.oniGetExtendedError();
            if p.is_null() {
                String::new()
            } else {
                CStr::from_ptr(p).to_string_lossy().trim().to_owned()
            }
        };
        Err(OpenNiError::Status {
            call,
            status,
            status_name: status_name(status),
            message,
        })
    }
}

/// OpenNI2's context is process-wide: every `OpenNi` shares one, and it is never shut down.
/// `oniShutdown` unloads the drivers while their threads may still be running: with Debian's
/// Dummy device that crashed the process one run in two. The daemon keeps its camera for its
/// whole life anyway, and reconnecting reuses the context.
static CONTEXT: Mutex<Option<Arc<Context>>> = Mutex::new(None);

/// A device as the library lists it.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct DeviceInfo {
    /// The URI to open it by.
    pub uri: String,
    /// Vendor name.
    pub vendor: String,
    /// Device name.
    pub name: String,
    /// USB vendor id (0 when the library does not say).
    pub usb_vendor_id: u16,
    pub usb_product_id: u16,
}

/// A depth video mode.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct VideoMode {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Frames per second.
    pub fps: u32,
    /// Millimetres per depth count: 1.0 or 0.1 (100 µm); 0 for a non-depth format.
    pub unit_mm: f64,
}

impl VideoMode {
    fn from_raw(mode: &sys::OniVideoMode) -> Self {
        Self {
            width: mode.resolutionX.max(0) as u32,
            height: mode.resolutionY.max(0) as u32,
            fps: mode.fps.max(0) as u32,
            unit_mm: match mode.pixelFormat {
                sys::ONI_PIXEL_FORMAT_DEPTH_1_MM => 1.0,
                sys::ONI_PIXEL_FORMAT_DEPTH_100_UM => 0.1,
                _ => 0.0,
            },
        }
    }

    fn to_raw(self) -> sys::OniVideoMode {
        sys::OniVideoMode {
            pixelFormat: if (self.unit_mm - 0.1).abs() < 1e-9 {
                sys::ONI_PIXEL_FORMAT_DEPTH_100_UM
            } else {
                sys::ONI_PIXEL_FORMAT_DEPTH_1_MM
            },
            resolutionX: self.width as c_int,
            resolutionY: self.height as c_int,
            fps: self.fps as c_int,
        }
    }
}

/// One depth frame, copied out of the library.
#[derive(Debug, Clone, PartialEq)]
pub struct RawDepth {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Millimetres per count.
    pub unit_mm: f64,
    /// Depth counts, row-major, 0 = no data.
    pub data: Vec<u16>,
    /// The device's timestamp, µs.
    pub timestamp_us: u64,
    /// The device's frame index.
    pub frame_index: i64,
}

/// A loaded and initialised OpenNI2.
#[derive(Clone)]
pub struct OpenNi {
    context: Arc<Context>,
    abi: Abi,
}

/// Reads a NUL-terminated string from a fixed field.
fn field_string(bytes: &[u8]) -> String {
    let end = bytes.iter().position(|b| *b == 0).unwrap_or(bytes.len());
    String::from_utf8_lossy(&bytes[..end]).trim().to_owned()
}

/// USB ids from a URI such as `2bc5/0403@1/7`, which PrimeSense-style drivers use.
fn ids_from_uri(uri: &str) -> Option<(u16, u16)> {
    let (ids, _) = uri.split_once('@')?;
    let (vendor, product) = ids.split_once('/')?;
    Some((
        u16::from_str_radix(vendor, 16).ok()?,
        u16::from_str_radix(product, 16).ok()?,
    ))
}

/// The common prefix of any library's `OniDeviceInfo` at `bytes`.
fn device_info(bytes: &[u8]) -> DeviceInfo {
    let uri = field_string(&bytes[0..256]);
    let ids = [bytes[768], bytes[769], bytes[770], bytes[771]];
    let (mut vendor_id, mut product_id) = (
        u16::from_ne_bytes([ids[0], ids[1]]),
        u16::from_ne_bytes([ids[2], ids[3]]),
    );
    if (vendor_id, product_id) == (0, 0)
        && let Some((v, p)) = ids_from_uri(&uri)
    {
        (vendor_id, product_id) = (v, p);
    }
    DeviceInfo {
        vendor: field_string(&bytes[256..512]),
        name: field_string(&bytes[512..768]),
        uri,
        usb_vendor_id: vendor_id,
        usb_product_id: product_id,
    }
}

impl OpenNi {
    /// Loads the library (a path, or a name the dynamic loader searches) and initialises it,
    /// or joins the context already running in this process.
    pub fn load(library: &Path, abi: Abi) -> Result<Self, OpenNiError> {
        let mut shared = CONTEXT.lock().unwrap_or_else(|e| e.into_inner());
        let tried = library.display().to_string();
        if let Some(context) = shared.as_ref().map(Arc::clone) {
            if context.library != tried {
                return Err(OpenNiError::Library {
                    tried,
                    reason: format!(
                        "OpenNI2 is already loaded from `{}` in this process, and its context \
                         is process-wide",
                        context.library
                    ),
                });
            }
            return Ok(Self { context, abi });
        }
        // SAFETY: loading runs the library's initialisers; OpenNI2's are sound to run once per
        // process, and the bindings require every symbol to be present.
        let api = unsafe { sys::OpenNI2::new(library) }.map_err(|err| OpenNiError::Library {
            tried: tried.clone(),
            reason: err.to_string(),
        })?;
        let context = Context {
            api: std::mem::ManuallyDrop::new(api),
            library: tried,
        };
        // SAFETY: plain call; the version is the one the bindings were generated for.
        let status = unsafe { context.api.oniInitialize(sys::ONI_API_VERSION as c_int) };
        context.check("oniInitialize", status)?;
        if std::env::var_os("TREADGAUGE_OPENNI_LOG").is_some_and(|v| v == "1") {
            // SAFETY: plain calls with values; OpenNI2 logs to the console (stdout) from then on.
            unsafe {
                context.api.oniSetLogMinSeverity(0);
                context.api.oniSetLogConsoleOutput(1);
            }
        }

        let context = Arc::new(context);
        *shared = Some(context.clone());
        Ok(Self { context, abi })
    }

    /// The library this context came from.
    pub fn library(&self) -> &str {
        &self.context.library
    }

    /// Devices connected now (file devices are not listed).
    pub fn devices(&self) -> Result<Vec<DeviceInfo>, OpenNiError> {
        let mut list: *mut sys::OniDeviceInfo = std::ptr::null_mut();
        let mut count: c_int = 0;
        // SAFETY: both out-pointers are valid; the library allocates the list.
        let status = unsafe { self.context.api.oniGetDeviceList(&mut list, &mut count) };
        self.context.check("oniGetDeviceList", status)?;
        let stride = self.abi.device_info_size();
        let mut devices = Vec::new();
        if !list.is_null() {
            for i in 0..count.max(0) as usize {
                // SAFETY: the library returned `count` entries of its own struct size, which
                // `stride` is configured to; only the first 772 bytes of each are read.
                let bytes = unsafe {
                    std::slice::from_raw_parts(
                        (list as *const u8).add(i * stride),
                        std::mem::size_of::<sys::OniDeviceInfo>(),
                    )
                };
                devices.push(device_info(bytes));
            }
            // SAFETY: the list came from oniGetDeviceList and is released once.
            let status = unsafe { self.context.api.oniReleaseDeviceList(list) };
            self.context.check("oniReleaseDeviceList", status)?;
        }
        Ok(devices)
    }

    /// Opens a device by URI: a listed device, `Dummy` (Debian's synthetic device), or a path
    /// to an `.oni` recording. An empty URI opens any device.
    pub fn open(&self, uri: &str) -> Result<Device, OpenNiError> {
        let c_uri = CString::new(uri).map_err(|_| OpenNiError::Nul(uri.to_owned()))?;
        let mut handle: sys::OniDeviceHandle = std::ptr::null_mut();
        let uri_ptr = if uri.is_empty() {
            std::ptr::null()
        } else {
            c_uri.as_ptr()
        };
        // SAFETY: `uri_ptr` is null (any device) or a NUL-terminated string alive for the
        // call; `handle` is a valid out-pointer.
        let status = unsafe { self.context.api.oniDeviceOpen(uri_ptr, &mut handle) };
        self.context.check("oniDeviceOpen", status)?;
        Ok(Device {
            inner: Rc::new(DeviceInner {
                context: self.context.clone(),
                handle,
                driver_joins_threads: !DUMMY_URIS.contains(&uri),
            }),
        })
    }
}

/// The URIs Debian's DummyDevice driver answers to.
const DUMMY_URIS: [&str; 3] = ["Dummy", "Oz", "PingPong"];

struct DeviceInner {
    context: Arc<Context>,
    handle: sys::OniDeviceHandle,
    /// False for the Dummy driver: its `OzStream::stop` only clears a flag and the stream is
    /// deleted while its thread still runs (use after free, a crash about 33 ms later). Its
    /// streams are stopped but never destroyed, and the device never closed.
    driver_joins_threads: bool,
}

impl Drop for DeviceInner {
    fn drop(&mut self) {
        if !self.driver_joins_threads {
            return;
        }
        // SAFETY: the handle came from oniDeviceOpen; every stream holds an Arc to this, so
        // none is alive.
        let _ = unsafe { self.context.api.oniDeviceClose(self.handle) };
    }
}

/// An open device; closed when it and its streams are dropped.
pub struct Device {
    inner: Rc<DeviceInner>,
}

impl Device {
    fn set_property<T>(&self, call: &'static str, id: u32, value: &T) -> Result<(), OpenNiError> {
        let d = &self.inner;
        // SAFETY: `value` points to a live `T` of the size passed.
        let status = unsafe {
            d.context.api.oniDeviceSetProperty(
                d.handle,
                id as c_int,
                (value as *const T).cast::<c_void>(),
                std::mem::size_of::<T>() as c_int,
            )
        };
        d.context.check(call, status)
    }

    /// What the device says about itself.
    pub fn info(&self) -> Result<DeviceInfo, OpenNiError> {
        let d = &self.inner;
        let mut buffer = DeviceInfoBuffer([0; 2048]);
        // SAFETY: the buffer is larger than either library's OniDeviceInfo and 8-aligned.
        let status = unsafe {
            d.context
                .api
                .oniDeviceGetInfo(d.handle, buffer.0.as_mut_ptr().cast::<sys::OniDeviceInfo>())
        };
        d.context.check("oniDeviceGetInfo", status)?;
        Ok(device_info(&buffer.0))
    }

    /// The depth sensor's video modes (empty without a depth sensor).
    pub fn depth_modes(&self) -> Vec<VideoMode> {
        let d = &self.inner;
        // SAFETY: the returned pointer is owned by the device and valid while it is open; it
        // is read here and not kept.
        unsafe {
            let info = d
                .context
                .api
                .oniDeviceGetSensorInfo(d.handle, sys::ONI_SENSOR_DEPTH);
            if info.is_null() || (*info).pSupportedVideoModes.is_null() {
                return Vec::new();
            }
            let info = &*info;
            std::slice::from_raw_parts(
                info.pSupportedVideoModes,
                info.numSupportedVideoModes.max(0) as usize,
            )
            .iter()
            .map(VideoMode::from_raw)
            .collect()
        }
    }

    /// Turns depth-to-colour registration on or off where the device supports it; returns
    /// whether it does.
    pub fn set_registration(&self, on: bool) -> Result<bool, OpenNiError> {
        let d = &self.inner;
        let mode = if on {
            sys::ONI_IMAGE_REGISTRATION_DEPTH_TO_COLOR
        } else {
            sys::ONI_IMAGE_REGISTRATION_OFF
        };
        // SAFETY: plain query on a live handle.
        let supported = unsafe {
            d.context
                .api
                .oniDeviceIsImageRegistrationModeSupported(d.handle, mode)
        } != 0;
        if supported {
            self.set_property(
                "oniDeviceSetProperty(IMAGE_REGISTRATION)",
                sys::ONI_DEVICE_PROPERTY_IMAGE_REGISTRATION,
                &mode,
            )?;
        }
        Ok(supported)
    }

    /// For `.oni` playback: the speed (−1: as fast as read, one frame per wait) and whether it
    /// loops.
    pub fn set_playback(&self, speed: f32, repeat: bool) -> Result<(), OpenNiError> {
        self.set_property(
            "oniDeviceSetProperty(PLAYBACK_SPEED)",
            sys::ONI_DEVICE_PROPERTY_PLAYBACK_SPEED,
            &speed,
        )?;
        // OniBool is a 4-byte int, not a Rust bool.
        let repeat: sys::OniBool = repeat.into();
        self.set_property(
            "oniDeviceSetProperty(PLAYBACK_REPEAT_ENABLED)",
            sys::ONI_DEVICE_PROPERTY_PLAYBACK_REPEAT_ENABLED,
            &repeat,
        )
    }

    /// Creates the depth stream, sets the mode (when given) and mirroring, and starts it.
    pub fn start_depth(
        &self,
        mode: Option<VideoMode>,
        mirror: bool,
    ) -> Result<DepthStream, OpenNiError> {
        let d = &self.inner;
        if self.depth_modes().is_empty() {
            return Err(OpenNiError::NoDepthSensor);
        }
        let mut handle: sys::OniStreamHandle = std::ptr::null_mut();
        // SAFETY: valid device handle and out-pointer.
        let status = unsafe {
            d.context
                .api
                .oniDeviceCreateStream(d.handle, sys::ONI_SENSOR_DEPTH, &mut handle)
        };
        d.context.check("oniDeviceCreateStream", status)?;
        let stream = DepthStream {
            inner: Rc::new(StreamInner {
                device: d.clone(),
                handle,
            }),
        };
        if let Some(mode) = mode {
            stream.set_property(
                "oniStreamSetProperty(VIDEO_MODE)",
                sys::ONI_STREAM_PROPERTY_VIDEO_MODE,
                &mode.to_raw(),
            )?;
        }
        let mirroring: sys::OniBool = mirror.into();
        // File devices cannot change mirroring; that is not an error worth stopping for.
        let _ = stream.set_property(
            "oniStreamSetProperty(MIRRORING)",
            sys::ONI_STREAM_PROPERTY_MIRRORING,
            &mirroring,
        );
        // SAFETY: valid stream handle.
        let status = unsafe { d.context.api.oniStreamStart(handle) };
        d.context.check("oniStreamStart", status)?;
        Ok(stream)
    }
}

struct StreamInner {
    device: Rc<DeviceInner>,
    handle: sys::OniStreamHandle,
}

impl Drop for StreamInner {
    fn drop(&mut self) {
        let api = &self.device.context.api;
        // SAFETY: the handle came from oniDeviceCreateStream on a device this keeps open;
        // recorders hold an Arc to this, so none uses it any more.
        unsafe {
            api.oniStreamStop(self.handle);
            if self.device.driver_joins_threads {
                api.oniStreamDestroy(self.handle);
            }
        }
    }
}

/// A started depth stream; stopped and destroyed on drop.
pub struct DepthStream {
    inner: Rc<StreamInner>,
}

impl DepthStream {
    fn set_property<T>(&self, call: &'static str, id: u32, value: &T) -> Result<(), OpenNiError> {
        let s = &self.inner;
        // SAFETY: `value` points to a live `T` of the size passed.
        let status = unsafe {
            s.device.context.api.oniStreamSetProperty(
                s.handle,
                id as c_int,
                (value as *const T).cast::<c_void>(),
                std::mem::size_of::<T>() as c_int,
            )
        };
        s.device.context.check(call, status)
    }

    /// The stream's current video mode.
    pub fn mode(&self) -> Result<VideoMode, OpenNiError> {
        let s = &self.inner;
        let mut mode = sys::OniVideoMode::default();
        let mut size = std::mem::size_of::<sys::OniVideoMode>() as c_int;
        // SAFETY: `mode` and `size` are valid and `size` is `mode`'s size.
        let status = unsafe {
            s.device.context.api.oniStreamGetProperty(
                s.handle,
                sys::ONI_STREAM_PROPERTY_VIDEO_MODE as c_int,
                (&mut mode as *mut sys::OniVideoMode).cast::<c_void>(),
                &mut size,
            )
        };
        s.device
            .context
            .check("oniStreamGetProperty(VIDEO_MODE)", status)?;
        Ok(VideoMode::from_raw(&mode))
    }

    /// Waits up to `timeout` for a frame; `None` when none came.
    pub fn read(&mut self, timeout: Duration) -> Result<Option<RawDepth>, OpenNiError> {
        let s = &self.inner;
        let api = &s.device.context.api;
        let mut streams = [s.handle];
        let mut ready: c_int = -1;
        let wait = timeout.as_millis().min(i32::MAX as u128) as c_int;
        // SAFETY: one valid stream handle and a valid out-pointer.
        let status = unsafe { api.oniWaitForAnyStream(streams.as_mut_ptr(), 1, &mut ready, wait) };
        if status == sys::ONI_STATUS_TIME_OUT {
            return Ok(None);
        }
        s.device.context.check("oniWaitForAnyStream", status)?;
        let mut frame: *mut sys::OniFrame = std::ptr::null_mut();
        // SAFETY: valid handle and out-pointer; the frame is released below on every path.
        let status = unsafe { api.oniStreamReadFrame(s.handle, &mut frame) };
        s.device.context.check("oniStreamReadFrame", status)?;
        if frame.is_null() {
            return Err(OpenNiError::BadFrame(
                "oniStreamReadFrame gave no frame".into(),
            ));
        }
        // SAFETY: the frame is valid until released; its data holds `dataSize` bytes.
        let copied = unsafe { copy_depth(&*frame) };
        // SAFETY: released exactly once.
        unsafe { api.oniFrameRelease(frame) };
        copied.map(Some)
    }

    /// Records this stream into an `.oni` file with OpenNI2's recorder (lossless).
    pub fn record(&self, path: &Path) -> Result<Recorder, OpenNiError> {
        let s = &self.inner;
        let api = &s.device.context.api;
        let name = path.to_string_lossy().into_owned();
        let c_name = CString::new(name.clone()).map_err(|_| OpenNiError::Nul(name))?;
        let mut handle: sys::OniRecorderHandle = std::ptr::null_mut();
        // SAFETY: NUL-terminated name alive for the call; valid out-pointer.
        let status = unsafe { api.oniCreateRecorder(c_name.as_ptr(), &mut handle) };
        s.device.context.check("oniCreateRecorder", status)?;
        let recorder = Recorder {
            stream: s.clone(),
            handle,
            path: path.to_owned(),
        };
        // SAFETY: valid recorder and stream handles.
        let status = unsafe { api.oniRecorderAttachStream(handle, s.handle, 0) };
        s.device.context.check("oniRecorderAttachStream", status)?;
        // SAFETY: valid recorder handle.
        let status = unsafe { api.oniRecorderStart(handle) };
        s.device.context.check("oniRecorderStart", status)?;
        Ok(recorder)
    }
}

/// Copies a depth frame, honouring its row stride.
///
/// # Safety
/// `frame.data` must point to `frame.dataSize` readable bytes.
unsafe fn copy_depth(frame: &sys::OniFrame) -> Result<RawDepth, OpenNiError> {
    let mode = VideoMode::from_raw(&frame.videoMode);
    if mode.unit_mm == 0.0 {
        return Err(OpenNiError::BadFrame(format!(
            "pixel format {} is not 16-bit depth",
            frame.videoMode.pixelFormat
        )));
    }
    let (w, h) = (frame.width.max(0) as usize, frame.height.max(0) as usize);
    let stride = if frame.stride > 0 {
        frame.stride as usize
    } else {
        w * 2
    };
    let size = frame.dataSize.max(0) as usize;
    if frame.data.is_null() || stride < w * 2 || size < stride * h.saturating_sub(1) + w * 2 {
        return Err(OpenNiError::BadFrame(format!(
            "{w}x{h} with stride {stride} does not fit {size} bytes"
        )));
    }
    // SAFETY: the caller guarantees `size` readable bytes at `data`; checked above that every
    // row lies inside them.
    let bytes = unsafe { std::slice::from_raw_parts(frame.data as *const u8, size) };
    let mut data = Vec::with_capacity(w * h);
    for row in 0..h {
        let line = &bytes[row * stride..row * stride + w * 2];
        data.extend(
            line.chunks_exact(2)
                .map(|p| u16::from_ne_bytes([p[0], p[1]])),
        );
    }
    Ok(RawDepth {
        width: w as u32,
        height: h as u32,
        unit_mm: mode.unit_mm,
        data,
        timestamp_us: frame.timestamp,
        frame_index: i64::from(frame.frameIndex),
    })
}

/// An `.oni` recorder attached to one stream; stopped and destroyed on drop.
pub struct Recorder {
    stream: Rc<StreamInner>,
    handle: sys::OniRecorderHandle,
    /// The file being written.
    pub path: PathBuf,
}

impl Drop for Recorder {
    fn drop(&mut self) {
        let api = &self.stream.device.context.api;
        // SAFETY: the handle came from oniCreateRecorder; destroyed once.
        unsafe {
            api.oniRecorderStop(self.handle);
            std::thread::sleep(std::time::Duration::from_millis(500));
            let _ = api.oniRecorderDestroy(&mut self.handle);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn device_info_reads_the_common_prefix_and_falls_back_to_the_uri_for_ids() {
        let mut bytes = vec![0u8; 1028];
        bytes[..13].copy_from_slice(b"2bc5/0403@1/7");
        bytes[256..262].copy_from_slice(b"Orbbec");
        bytes[512..521].copy_from_slice(b"Astra Pro");
        let info = device_info(&bytes);
        assert_eq!(info.uri, "2bc5/0403@1/7");
        assert_eq!(
            (info.vendor.as_str(), info.name.as_str()),
            ("Orbbec", "Astra Pro")
        );
        assert_eq!((info.usb_vendor_id, info.usb_product_id), (0x2bc5, 0x0403));
        bytes[768..770].copy_from_slice(&0x1d27u16.to_ne_bytes());
        bytes[770..772].copy_from_slice(&0x0601u16.to_ne_bytes());
        let info = device_info(&bytes);
        assert_eq!((info.usb_vendor_id, info.usb_product_id), (0x1d27, 0x0601));
        assert_eq!(ids_from_uri("Dummy"), None);
    }

    #[test]
    fn a_missing_library_says_what_was_tried_and_how_to_install_one() {
        let err = OpenNi::load(Path::new("/nonexistent/libOpenNI2.so.0"), Abi::Debian)
            .err()
            .expect("no such library");
        let text = err.to_string();
        assert!(text.contains("/nonexistent/libOpenNI2.so.0"), "{text}");
        assert!(text.contains("apt-get install libopenni2-0"), "{text}");
    }
}
