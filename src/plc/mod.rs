//! The PLC side: a Modbus adapter over the line state ([`crate::line`]). The contract's register
//! table ([`registers`]: addresses, and the places of the line's named bits and codes),
//! encoding of the line's results and status into words ([`encode`]), the map as a view of the
//! line ([`map`]: reads encode it, writes decode into line commands), the registers decoded
//! back into named values ([`readout`], for `plc-status` and tests that play the PLC) and the
//! Modbus TCP server around the shared line ([`server`]), which lets through only frames
//! [`request_guard`] passes, per connection ([`connection`], its log limited by [`peer_log`]).
//! Imports point inwards: `plc` reads `line` and `verdict`, never the other way.

pub mod connection;
pub mod encode;
pub mod map;
pub mod peer_log;
pub mod readout;
pub mod registers;
pub mod request_guard;
pub mod server;
