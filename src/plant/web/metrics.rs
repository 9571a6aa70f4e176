//! `/metrics`: the daemon's counters and latencies in the Prometheus exposition format
//! (OpenMetrics text), encoded by `prometheus-client`. The latency histograms are fed as
//! pieces and frames come in; the counters and gauges are read from the line state at each
//! scrape, so they are the very values the PLC is shown.

use std::sync::{Arc, OnceLock};

use prometheus_client::collector::Collector;
use prometheus_client::encoding::{DescriptorEncoder, EncodeMetric};
use prometheus_client::metrics::counter::ConstCounter;
use prometheus_client::metrics::gauge::ConstGauge;
use prometheus_client::metrics::histogram::{Histogram, exponential_buckets};
use prometheus_client::registry::{Registry, Unit};

use super::live::{LineSnapshot, saturated_u16};
use crate::line::SharedLine;
use crate::plant::mqtt::MqttLink;

/// The Content-Type of the exposition.
pub(super) const CONTENT_TYPE: &str = "application/openmetrics-text; version=1.0.0; charset=utf-8";

/// Latency buckets, s: 1 ms doubling to about 16 s.
fn latency_buckets() -> impl Iterator<Item = f64> {
    exponential_buckets(0.001, 2.0, 15)
}

/// The metrics other parts of the daemon feed. Cheap to clone; all clones share the values.
#[derive(Debug, Clone)]
pub struct Metrics {
    inner: Arc<Inner>,
}

#[derive(Debug)]
struct Inner {
    frame_latency: Histogram,
    verdict_latency: Histogram,
    /// The MQTT link, where one is configured.
    mqtt: OnceLock<MqttLink>,
}

impl Default for Metrics {
    fn default() -> Self {
        Self {
            inner: Arc::new(Inner {
                frame_latency: Histogram::new(latency_buckets()),
                verdict_latency: Histogram::new(latency_buckets()),
                mqtt: OnceLock::new(),
            }),
        }
    }
}

impl Metrics {
    /// Reports the MQTT link's backlog and connection from now on. Without it the page shows
    /// "MQTT: not configured" and `/metrics` has no `treadgauge_mqtt_*` gauges.
    pub fn watch_mqtt(&self, link: MqttLink) {
        let _ = self.inner.mqtt.set(link);
    }

    /// Results waiting for the MQTT broker's acknowledgement; `None`: no MQTT link.
    pub fn mqtt_backlog(&self) -> Option<u64> {
        self.inner.mqtt.get().map(MqttLink::backlog)
    }

    /// Results pruned before the MQTT broker took them (`[mqtt] max_backlog_rows`), in all
    /// the store's history; `None`: no MQTT link.
    pub fn mqtt_dropped(&self) -> Option<u64> {
        self.inner.mqtt.get().map(MqttLink::dropped)
    }

    /// Connected to the MQTT broker now; `None`: no MQTT link.
    pub fn mqtt_connected(&self) -> Option<bool> {
        self.inner.mqtt.get().map(MqttLink::connected)
    }

    /// One frame measured `us` after its acquisition.
    pub(super) fn observe_frame_latency_us(&self, us: u32) {
        self.inner.frame_latency.observe(f64::from(us) / 1e6);
    }

    /// One verdict in the registers `ms` after its piece's last frame.
    pub(super) fn observe_verdict_latency_ms(&self, ms: f64) {
        self.inner.verdict_latency.observe(ms / 1e3);
    }

    /// The registry to encode: the histograms, and a collector that reads `line` at each
    /// scrape.
    pub(super) fn registry(&self, line: SharedLine) -> Registry {
        let mut registry = Registry::default();
        registry.register_with_unit(
            "treadgauge_frame_latency",
            "From a frame's acquisition to its measurement done",
            Unit::Seconds,
            self.inner.frame_latency.clone(),
        );
        registry.register_with_unit(
            "treadgauge_verdict_latency",
            "From the last frame a piece was seen in to its verdict in the PLC registers",
            Unit::Seconds,
            self.inner.verdict_latency.clone(),
        );
        registry.register_collector(Box::new(LineCollector {
            line,
            metrics: self.clone(),
        }));
        registry
    }
}

/// The text exposition of `registry`.
pub(super) fn encode(registry: &Registry) -> String {
    let mut text = String::new();
    // Writing into a String cannot fail; an encoder error would be a bug in a collector.
    if let Err(err) = prometheus_client::encoding::text::encode(&mut text, registry) {
        tracing::error!(error = %err, "cannot encode the metrics");
    }
    text
}

/// The line's counters and gauges, read at scrape time.
#[derive(Debug)]
struct LineCollector {
    line: SharedLine,
    metrics: Metrics,
}

fn counter(encoder: &mut DescriptorEncoder, name: &str, help: &str, value: u64) -> FmtResult {
    let metric = ConstCounter::new(value);
    metric.encode(encoder.encode_descriptor(name, help, None, metric.metric_type())?)
}

fn gauge(encoder: &mut DescriptorEncoder, name: &str, help: &str, value: f64) -> FmtResult {
    let metric = ConstGauge::new(value);
    metric.encode(encoder.encode_descriptor(name, help, None, metric.metric_type())?)
}

type FmtResult = Result<(), std::fmt::Error>;

impl Collector for LineCollector {
    fn encode(&self, mut encoder: DescriptorEncoder) -> FmtResult {
        let d = LineSnapshot::take(&self.line).status;
        let e = &mut encoder;
        counter(
            e,
            "treadgauge_pieces",
            "Pieces published (IR 11-12)",
            d.pieces_total.into(),
        )?;
        let failed = d.pieces_failed.into();
        counter(
            e,
            "treadgauge_pieces_failed",
            "Pieces that failed (IR 13-14)",
            failed,
        )?;
        let help = "Results dropped from the full FIFO before the PLC acknowledged them (IR 15-16)";
        counter(
            e,
            "treadgauge_results_dropped",
            help,
            d.results_dropped.into(),
        )?;
        let help = "Frames dropped by acquisition or refused by the worker (IR 17)";
        let dropped = saturated_u16(d.frames_dropped);
        counter(e, "treadgauge_frames_dropped", help, dropped.into())?;
        gauge(
            e,
            "treadgauge_camera_fps",
            "Camera frames per second",
            f64::from(d.camera_fps_x10) / 10.0,
        )?;
        let help = "1 while the camera delivers frames";
        gauge(e, "treadgauge_camera_ok", help, flag(d.flags.camera_ok))?;
        let help = "1 while measuring is enabled (HR 2 b1)";
        gauge(e, "treadgauge_measuring", help, flag(d.measure_enabled))?;
        let help = "1 while the PLC's heartbeat is lost (status b7)";
        gauge(
            e,
            "treadgauge_plc_heartbeat_lost",
            help,
            flag(d.flags.plc_heartbeat_lost),
        )?;
        let help = "Results stored and waiting for the PLC's acknowledgement (IR 103)";
        gauge(
            e,
            "treadgauge_store_backlog",
            help,
            d.results_waiting as f64,
        )?;
        if let Some(backlog) = self.metrics.mqtt_backlog() {
            let help = "Results waiting for the MQTT broker's acknowledgement";
            gauge(e, "treadgauge_mqtt_backlog", help, backlog as f64)?;
        }
        if let Some(dropped) = self.metrics.mqtt_dropped() {
            let help = "Results pruned before the MQTT broker took them ([mqtt] max_backlog_rows; \
                        table losses, cause mqtt_backlog)";
            counter(e, "treadgauge_mqtt_dropped", help, dropped)?;
        }
        if let Some(connected) = self.metrics.mqtt_connected() {
            let help = "Connected to the MQTT broker (1) or not (0)";
            gauge(
                e,
                "treadgauge_mqtt_connected",
                help,
                f64::from(u8::from(connected)),
            )?;
        }
        Ok(())
    }
}

fn flag(on: bool) -> f64 {
    if on { 1.0 } else { 0.0 }
}
