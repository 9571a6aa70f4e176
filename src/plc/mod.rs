//! The PLC side, after the verdict: the contract's register table ([`registers`]), encoding of
//! reports and state into words ([`encode`]), the results handshake ([`handshake`]), the map as
//! pure state ([`map`]), the registers decoded back into named values ([`readout`]), a frame
//! source's state as camera codes ([`camera_codes`]) and the Modbus TCP server around the map
//! ([`server`]), which lets through only frames [`request_guard`] passes, per connection
//! ([`connection`], its log limited by [`peer_log`]). Imports point inwards: `plc` reads
//! `camera` and `verdict`, never the other way.

pub mod camera_codes;
pub mod connection;
pub mod encode;
mod handshake;
pub mod map;
pub mod peer_log;
pub mod readout;
pub mod registers;
pub mod request_guard;
pub mod server;
