//! The PLC side: the register map as pure state ([`map`]) and the Modbus TCP server around it
//! ([`server`]).

pub mod map;
pub mod server;
