//! The payloads: a result is the history's JSON object ([`ResultRecord`]) with the topic's
//! `line` and `station` added (its `id`, `run_id` and `seq` are in the record); the retained
//! status says whether this gauge is online, which start of the daemon it is and its version.

use serde::Serialize;

use crate::store::ResultRecord;

/// One result as published on `…/result`.
#[derive(Serialize)]
struct ResultMessage<'a> {
    line: &'a str,
    station: &'a str,
    #[serde(flatten)]
    record: &'a ResultRecord,
}

/// The JSON of `record` for `line`/`station`.
pub fn result_payload(line: &str, station: &str, record: &ResultRecord) -> Vec<u8> {
    let message = ResultMessage {
        line,
        station,
        record,
    };
    // A record is plain data (strings, numbers, options): serialising it cannot fail.
    serde_json::to_vec(&message).unwrap_or_default()
}

/// The retained status on `…/status`.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct Status {
    /// `true` while connected; `false` after a clean stop or as the broker's last will.
    pub online: bool,
    /// The daemon start publishing.
    pub run_id: String,
    /// treadgauge's version.
    pub version: String,
    /// UTC, RFC 3339: when this status was made (for the last will: when the connection it
    /// belongs to was opened; the broker publishes it later, when the connection is lost).
    pub time: String,
}

impl Status {
    /// The status now.
    pub fn now(online: bool, run_id: &str) -> Self {
        Self {
            online,
            run_id: run_id.to_owned(),
            version: env!("CARGO_PKG_VERSION").to_owned(),
            time: format!("{:.3}", jiff::Timestamp::now()),
        }
    }

    /// Its JSON.
    pub fn payload(&self) -> Vec<u8> {
        serde_json::to_vec(self).unwrap_or_default()
    }
}
