//! CDR payloads as ROS 2 puts them on the wire and in bags: a 4-byte encapsulation header
//! (representation identifier, big-endian, then two option bytes) followed by the plain CDR
//! body, whose alignment counts from the first body byte.
//!
//! Written: `CDR_LE` (0x0001), what rmw implementations publish on little-endian hosts.
//! Read: `CDR_LE` and `CDR_BE` (0x0000). XCDR2 and PL_CDR representations are refused.

use crate::messages::RosMessage;
use byteorder::{BigEndian, LittleEndian};

/// The encapsulation header of a little-endian plain CDR payload.
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];
const CDR_BE_ID: [u8; 2] = [0x00, 0x00];
const CDR_LE_ID: [u8; 2] = [0x00, 0x01];

/// A message as a little-endian CDR payload with its encapsulation header.
pub fn encode<T: RosMessage>(msg: &T) -> Result<Vec<u8>, String> {
    let body = cdr_encoding::to_vec::<T, LittleEndian>(msg)
        .map_err(|e| format!("{}: CDR encoding failed: {e}", T::TYPE_NAME))?;
    let mut out = Vec::with_capacity(CDR_LE_HEADER.len() + body.len());
    out.extend_from_slice(&CDR_LE_HEADER);
    out.extend_from_slice(&body);
    Ok(out)
}

/// Decodes a payload (encapsulation header + CDR body) as `T`; the error says what is wrong
/// in words, without the topic (the caller names it).
pub fn decode<T: RosMessage>(payload: &[u8]) -> Result<T, String> {
    let (id, body) = match payload {
        [a, b, _, _, body @ ..] => ([*a, *b], body),
        _ => {
            return Err(format!(
                "{}: payload of {} bytes is shorter than the 4-byte CDR header",
                T::TYPE_NAME,
                payload.len()
            ))
        }
    };
    let decoded = match id {
        CDR_LE_ID => cdr_encoding::from_bytes::<T, LittleEndian>(body),
        CDR_BE_ID => cdr_encoding::from_bytes::<T, BigEndian>(body),
        other => {
            return Err(format!(
                "{}: unsupported CDR representation 0x{:02x}{:02x} (plain CDR_LE / CDR_BE only)",
                T::TYPE_NAME,
                other[0],
                other[1]
            ))
        }
    };
    decoded
        .map(|(msg, _)| msg)
        .map_err(|e| format!("{}: malformed CDR payload: {e}", T::TYPE_NAME))
}
