//! A message's serialised form as ROS 2 puts it on the wire and rosbag2 into a bag: the
//! 4-byte encapsulation header (`00 01 00 00` little endian, `00 00 00 00` big endian),
//! then plain CDR (XCDR1) of the fields, by `cdr-encoding` (the codec ros2-client uses).

use byteorder::{BigEndian, LittleEndian};
use serde::de::DeserializeOwned;
use serde::Serialize;

/// Encapsulation identifier of little-endian plain CDR (the first two header bytes).
pub const CDR_LE: [u8; 2] = [0x00, 0x01];
/// Encapsulation identifier of big-endian plain CDR.
pub const CDR_BE: [u8; 2] = [0x00, 0x00];
/// Size of the encapsulation header (identifier + 2 option bytes).
pub const ENCAPSULATION_LEN: usize = 4;

/// Bytes that are not the message their type says.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CdrError {
    /// The bytes are fewer than the header.
    #[error("shorter than the 4-byte CDR encapsulation header ({len} bytes)")]
    NoHeader {
        /// How many bytes there were.
        len: usize,
    },
    /// The encapsulation identifier (the first two bytes, given here) is not plain CDR.
    #[error(
        "unsupported CDR encapsulation {0:02x} {1:02x} (plain CDR 00 00 / 00 01 expected; \
         XCDR2 and parameter-list CDR are not read)"
    )]
    Encapsulation(u8, u8),
    /// The body does not decode as the type.
    #[error("{len} bytes of CDR do not decode: {reason}")]
    Decode {
        /// The length of the whole serialised message, header included.
        len: usize,
        /// The decoder's error.
        reason: String,
    },
    /// The message cannot be serialised (the encoder's error).
    #[error("cannot encode: {0}")]
    Encode(String),
}

/// Appends the little-endian serialised message to `buf` (cleared first), so a hot loop
/// reuses one buffer.
pub fn to_cdr_into<M: Serialize>(m: &M, buf: &mut Vec<u8>) -> Result<(), CdrError> {
    buf.clear();
    buf.extend_from_slice(&CDR_LE);
    buf.extend_from_slice(&[0, 0]);
    // Alignment counts from the first byte the serializer writes, i.e. after the header.
    cdr_encoding::to_writer::<M, LittleEndian, _>(&mut *buf, m)
        .map_err(|e| CdrError::Encode(e.to_string()))
}

/// The little-endian serialised message, encapsulation header first.
pub fn to_cdr<M: Serialize>(m: &M) -> Result<Vec<u8>, CdrError> {
    let mut buf = Vec::with_capacity(128);
    to_cdr_into(m, &mut buf)?;
    Ok(buf)
}

/// Reads either byte order. Trailing bytes (alignment padding) are allowed.
pub fn from_cdr<M: DeserializeOwned>(bytes: &[u8]) -> Result<M, CdrError> {
    if bytes.len() < ENCAPSULATION_LEN {
        return Err(CdrError::NoHeader { len: bytes.len() });
    }
    let body = &bytes[ENCAPSULATION_LEN..];
    let decoded = match [bytes[0], bytes[1]] {
        CDR_LE => cdr_encoding::from_bytes::<M, LittleEndian>(body),
        CDR_BE => cdr_encoding::from_bytes::<M, BigEndian>(body),
        [a, b] => return Err(CdrError::Encapsulation(a, b)),
    };
    decoded.map(|(m, _)| m).map_err(|e| CdrError::Decode {
        len: bytes.len(),
        reason: e.to_string(),
    })
}

/// Reads a CDR string strictly: its length counts a terminating NUL, which must be there
/// and be the only one. `cdr-encoding` alone accepts a string whose last byte is not NUL
/// (dropping that byte), so a truncated or corrupt string would pass as a shorter one.
/// A length of 0 (no terminator at all) is read as the empty string, as some DDS
/// implementations write it. Other formats (YAML, JSON) hand over text, taken as it is.
pub(crate) fn strict_string<'de, D: serde::Deserializer<'de>>(d: D) -> Result<String, D::Error> {
    d.deserialize_bytes(StrictString)
}

/// [`strict_string`] for each element of a `string[]`.
pub(crate) fn strict_strings<'de, D: serde::Deserializer<'de>>(
    d: D,
) -> Result<Vec<String>, D::Error> {
    #[derive(serde::Deserialize)]
    struct S(#[serde(deserialize_with = "strict_string")] String);
    let v: Vec<S> = serde::Deserialize::deserialize(d)?;
    Ok(v.into_iter().map(|s| s.0).collect())
}

struct StrictString;

impl serde::de::Visitor<'_> for StrictString {
    type Value = String;

    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str("a NUL-terminated UTF-8 string")
    }

    fn visit_bytes<E: serde::de::Error>(self, v: &[u8]) -> Result<String, E> {
        let text = match v.split_last() {
            None => return Ok(String::new()),
            Some((0, text)) => text,
            Some((last, _)) => {
                return Err(E::custom(format!(
                    "string of {} bytes does not end in NUL (last byte {last:#04x})",
                    v.len()
                )))
            }
        };
        if let Some(i) = text.iter().position(|b| *b == 0) {
            return Err(E::custom(format!(
                "string of {} bytes has a NUL at byte {i}, before its end",
                v.len()
            )));
        }
        std::str::from_utf8(text)
            .map(str::to_owned)
            .map_err(|e| E::custom(format!("string is not UTF-8: {e}")))
    }

    fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<String, E> {
        Ok(v.to_owned())
    }
}
