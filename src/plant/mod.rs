//! What leaves the box besides the PLC registers: results to the plant's MQTT broker
//! ([`mqtt`]) and the read-only status page with its metrics and JSON API ([`web`]).

pub mod mqtt;
pub mod web;
