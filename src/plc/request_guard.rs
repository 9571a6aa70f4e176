//! The Modbus TCP request check that runs before tokio-modbus decodes a frame: the MBAP header
//! and the PDU's function code, quantities and byte counts, and their agreement with each other
//! and with the frame's length. tokio-modbus 0.17 trusts some of these (an FC15 whose quantity
//! exceeds its byte count indexes past its data and panics), so only frames this module passes
//! reach its decoder; every other frame is answered here with an exception or ends the
//! connection. Pure: bytes in, a decision out.

/// The MBAP header: transaction id, protocol id, length, unit id.
pub const MBAP_LEN: usize = 7;
/// The largest PDU the protocol allows (function code and data).
pub const MAX_PDU_LEN: usize = 253;
/// The largest frame: an MBAP header and the largest PDU.
pub const MAX_FRAME_LEN: usize = MBAP_LEN + MAX_PDU_LEN;

/// The function codes the map serves; every other one is answered with exception 01 here.
mod function {
    /// FC03.
    pub const READ_HOLDING: u8 = 0x03;
    /// FC04.
    pub const READ_INPUT: u8 = 0x04;
    /// FC06.
    pub const WRITE_SINGLE: u8 = 0x06;
    /// FC16.
    pub const WRITE_MULTIPLE: u8 = 0x10;
    /// FC23.
    pub const READ_WRITE_MULTIPLE: u8 = 0x17;
}

/// Quantity limits of the Modbus application protocol (v1.1b3), per function.
mod limit {
    /// Registers one FC03/FC04 (and FC23's read) may ask for.
    pub const READ: u16 = 125;
    /// Registers one FC16 may write.
    pub const WRITE: u16 = 123;
    /// Registers one FC23 may write.
    pub const READ_WRITE_WRITE: u16 = 121;
}

/// Exception codes this module answers with.
mod code {
    /// 01: function not served.
    pub const ILLEGAL_FUNCTION: u8 = 0x01;
    /// 03: quantity, byte count or length wrong.
    pub const ILLEGAL_VALUE: u8 = 0x03;
    /// 0B: unit id not answered.
    pub const GATEWAY_TARGET: u8 = 0x0B;
}

/// Why a connection is closed rather than answered: the framing itself cannot be trusted, so
/// there is no frame boundary to answer and resume after.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CloseReason {
    /// The protocol id is not 0 (not Modbus).
    ProtocolId(u16),
    /// The MBAP length is below 2 (no function code) or above 254 (a PDU over 253 bytes).
    Length(u16),
    /// A function code with the exception bit set is not a request.
    ExceptionFunction(u8),
}

impl std::fmt::Display for CloseReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::ProtocolId(id) => write!(f, "protocol id {id}, not 0 (not Modbus TCP)"),
            Self::Length(len) => write!(f, "MBAP length {len}, outside 2..=254"),
            Self::ExceptionFunction(fc) => write!(f, "function code 0x{fc:02X} is not a request"),
        }
    }
}

/// Why a complete frame is answered with an exception instead of being served.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Refusal {
    /// A function the map does not serve (exception 01).
    Function(u8),
    /// The PDU's length, quantity or byte count is wrong or they disagree (exception 03).
    Malformed(u8),
    /// A unit id outside the allow-list (exception 0B).
    Unit(u8),
}

/// What to do with the bytes at the front of a connection's input.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Decision {
    /// Not a whole frame yet: read more.
    Incomplete,
    /// The first `len` bytes are a well-formed request for tokio-modbus.
    Valid(usize),
    /// The first `len` bytes are one frame to drop, answered with `reply` (an exception frame).
    Reply {
        /// Bytes the frame takes.
        len: usize,
        /// The exception response, MBAP header included.
        reply: [u8; 9],
        /// Why it was refused.
        refusal: Refusal,
    },
    /// The framing is broken: close the connection.
    Close(CloseReason),
}

/// Decides on the frame at the front of `input`. `unit_ids` is the allow-list (empty: any).
pub fn inspect(input: &[u8], unit_ids: &[u8]) -> Decision {
    if input.len() < MBAP_LEN {
        return Decision::Incomplete;
    }
    let protocol = u16::from_be_bytes([input[2], input[3]]);
    if protocol != 0 {
        return Decision::Close(CloseReason::ProtocolId(protocol));
    }
    let length = u16::from_be_bytes([input[4], input[5]]);
    let pdu_len = usize::from(length).wrapping_sub(1);
    if !(1..=MAX_PDU_LEN).contains(&pdu_len) {
        return Decision::Close(CloseReason::Length(length));
    }
    let len = MBAP_LEN + pdu_len;
    if input.len() < len {
        return Decision::Incomplete;
    }
    let (unit, pdu) = (input[6], &input[MBAP_LEN..len]);
    let function = pdu[0];
    if function >= 0x80 {
        return Decision::Close(CloseReason::ExceptionFunction(function));
    }
    let refusal = if !unit_ids.is_empty() && !unit_ids.contains(&unit) {
        Some(Refusal::Unit(unit))
    } else {
        check_pdu(pdu)
    };
    match refusal {
        None => Decision::Valid(len),
        Some(refusal) => {
            let exception = match refusal {
                Refusal::Function(_) => code::ILLEGAL_FUNCTION,
                Refusal::Malformed(_) => code::ILLEGAL_VALUE,
                Refusal::Unit(_) => code::GATEWAY_TARGET,
            };
            let reply = [
                input[0],
                input[1],
                0,
                0,
                0,
                3,
                unit,
                function | 0x80,
                exception,
            ];
            Decision::Reply {
                len,
                reply,
                refusal,
            }
        }
    }
}

/// Checks a PDU of a function below 0x80: None when tokio-modbus may decode it.
fn check_pdu(pdu: &[u8]) -> Option<Refusal> {
    let function = pdu[0];
    let word = |at: usize| {
        pdu.get(at..at + 2)
            .map(|w| u16::from_be_bytes([w[0], w[1]]))
    };
    let well_formed = match function {
        function::READ_HOLDING | function::READ_INPUT => {
            pdu.len() == 5 && word(3).is_some_and(|qty| (1..=limit::READ).contains(&qty))
        }
        function::WRITE_SINGLE => pdu.len() == 5,
        function::WRITE_MULTIPLE => word(3)
            .is_some_and(|qty| (1..=limit::WRITE).contains(&qty) && counted_words(pdu, 5, qty)),
        function::READ_WRITE_MULTIPLE => {
            let read_ok = word(3).is_some_and(|qty| (1..=limit::READ).contains(&qty));
            let write_ok = word(7).is_some_and(|qty| {
                (1..=limit::READ_WRITE_WRITE).contains(&qty) && counted_words(pdu, 9, qty)
            });
            read_ok && write_ok
        }
        _ => return Some(Refusal::Function(function)),
    };
    (!well_formed).then_some(Refusal::Malformed(function))
}

/// Whether the byte count at `at` is two per register of `quantity` and the PDU ends right
/// after those bytes.
fn counted_words(pdu: &[u8], at: usize, quantity: u16) -> bool {
    pdu.get(at).is_some_and(|&count| {
        usize::from(count) == 2 * usize::from(quantity) && pdu.len() == at + 1 + usize::from(count)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(unit: u8, pdu: &[u8]) -> Vec<u8> {
        let mut f = vec![0x12, 0x34, 0, 0];
        f.extend_from_slice(&((pdu.len() + 1) as u16).to_be_bytes());
        f.push(unit);
        f.extend_from_slice(pdu);
        f
    }

    fn refused(decision: Decision) -> (usize, [u8; 9]) {
        match decision {
            Decision::Reply { len, reply, .. } => (len, reply),
            other => panic!("expected a reply, got {other:?}"),
        }
    }

    #[test]
    fn well_formed_requests_pass_whole() {
        let reads = frame(1, &[0x04, 0, 100, 0, 40]);
        assert_eq!(inspect(&reads, &[]), Decision::Valid(12));
        let write = frame(1, &[0x10, 0, 0, 0, 2, 4, 0, 1, 0, 2]);
        let mut two = write.clone();
        two.extend_from_slice(&reads);
        assert_eq!(inspect(&two, &[]), Decision::Valid(write.len()));
        let rw = frame(1, &[0x17, 0, 0, 0, 1, 0, 1, 0, 1, 2, 0, 7]);
        assert_eq!(inspect(&rw, &[]), Decision::Valid(rw.len()));
        assert_eq!(
            inspect(&frame(9, &[0x06, 0, 1, 0, 5]), &[1, 9]),
            Decision::Valid(12)
        );
    }

    #[test]
    fn partial_frames_wait_for_more() {
        let reads = frame(1, &[0x04, 0, 100, 0, 40]);
        for cut in 0..reads.len() {
            assert_eq!(inspect(&reads[..cut], &[]), Decision::Incomplete, "{cut}");
        }
    }

    #[test]
    fn fc15_with_a_quantity_beyond_its_bytes_is_answered_01_not_decoded() {
        // The frame that panicked inside tokio-modbus 0.17: 256 coils in one byte.
        let (len, reply) = refused(inspect(&frame(1, &[0x0F, 0, 0, 1, 0, 1, 0xFF]), &[]));
        assert_eq!(len, 14);
        assert_eq!(reply, [0x12, 0x34, 0, 0, 0, 3, 1, 0x8F, 0x01]);
    }

    #[test]
    fn counts_that_disagree_are_answered_03() {
        let cases: &[&[u8]] = &[
            &[0x10, 0, 0, 0x80, 0, 0],                // quantity 0x8000, byte count 0
            &[0x10, 0, 0, 0, 2, 4, 0, 1],             // two words announced, one sent
            &[0x10, 0, 0, 0, 1, 2, 0, 1, 0, 2],       // a word more than counted
            &[0x10, 0, 0, 0, 0, 0],                   // quantity 0
            &[0x03, 0, 0, 0, 126],                    // over 125
            &[0x04, 0, 0, 0],                         // short
            &[0x04, 0, 0, 0, 1, 0],                   // long
            &[0x06, 0, 1],                            // short
            &[0x17, 0, 0, 0, 1, 0, 0, 0, 122, 244],   // write quantity over 121
            &[0x17, 0, 0, 0, 0, 0, 0, 0, 1, 2, 0, 1], // read quantity 0
            &[0x17, 0, 0, 0, 1, 0, 0, 0, 1, 2, 0],    // byte short
            &[0x10],                                  // function code alone
        ];
        for pdu in cases {
            let (len, reply) = refused(inspect(&frame(1, pdu), &[]));
            assert_eq!(len, 7 + pdu.len(), "{pdu:02X?}");
            assert_eq!(reply[7..], [pdu[0] | 0x80, 0x03], "{pdu:02X?}");
        }
    }

    #[test]
    fn unserved_functions_and_units_are_answered() {
        for fc in [0x00, 0x01, 0x02, 0x05, 0x0F, 0x11, 0x16, 0x2B, 0x41, 0x7F] {
            let (_, reply) = refused(inspect(&frame(1, &[fc, 0, 0, 0, 1]), &[]));
            assert_eq!(reply[7..], [fc | 0x80, 0x01]);
        }
        let (_, reply) = refused(inspect(&frame(2, &[0x04, 0, 0, 0, 1]), &[1]));
        assert_eq!(reply[6..], [2, 0x84, 0x0B]);
    }

    #[test]
    fn broken_framing_closes() {
        let mut f = frame(1, &[0x04, 0, 0, 0, 1]);
        f[3] = 1;
        assert_eq!(
            inspect(&f, &[]),
            Decision::Close(CloseReason::ProtocolId(1))
        );
        for length in [0u16, 1, 255, 0xFFFF] {
            let mut f = frame(1, &[0x04, 0, 0, 0, 1]);
            f[4..6].copy_from_slice(&length.to_be_bytes());
            assert_eq!(
                inspect(&f, &[]),
                Decision::Close(CloseReason::Length(length))
            );
        }
        assert_eq!(
            inspect(&frame(1, &[0x84, 0x02]), &[]),
            Decision::Close(CloseReason::ExceptionFunction(0x84))
        );
    }
}
