//! The CDR (XCDR1) wire format of ROS 2 messages, written by hand for the few plain
//! types this crate needs: a serde data model buys nothing here, and the layout must be
//! checkable byte by byte (see the tests).
//!
//! A serialised message is a 4-byte encapsulation header (`00 01 00 00` for little
//! endian, `00 00 00 00` for big endian), then the fields in declaration order. Every
//! primitive is aligned to its own size, counted from the first byte *after* the
//! header; a `string` is a `u32` length that includes the terminating NUL, the bytes and
//! the NUL; a sequence is a `u32` element count, then the elements.

/// Encapsulation identifier of little-endian plain CDR (the first two header bytes).
pub const CDR_LE: [u8; 2] = [0x00, 0x01];
/// Encapsulation identifier of big-endian plain CDR.
pub const CDR_BE: [u8; 2] = [0x00, 0x00];
/// Size of the encapsulation header (identifier + 2 option bytes).
pub const ENCAPSULATION_LEN: usize = 4;

/// A message whose bytes are not what its type says.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CdrError {
    #[error("shorter than the 4-byte CDR encapsulation header ({len} bytes)")]
    NoHeader { len: usize },
    #[error(
        "unsupported CDR encapsulation {0:02x} {1:02x} (plain CDR 00 00 / 00 01 expected; \
         XCDR2 and parameter-list CDR are not read)"
    )]
    Encapsulation(u8, u8),
    #[error("ends at byte {len} while reading {what} at offset {offset} ({need} bytes needed)")]
    Truncated {
        what: &'static str,
        offset: usize,
        need: usize,
        len: usize,
    },
    #[error("string at offset {offset} is not NUL-terminated")]
    Unterminated { offset: usize },
    #[error("string at offset {offset} is not UTF-8")]
    NotUtf8 { offset: usize },
}

/// Little-endian CDR serialiser. The buffer starts with the encapsulation header.
#[derive(Debug, Clone)]
pub struct CdrWriter {
    buf: Vec<u8>,
}

impl Default for CdrWriter {
    fn default() -> Self {
        Self::new()
    }
}

impl CdrWriter {
    pub fn new() -> Self {
        Self::with_buffer(Vec::with_capacity(128))
    }

    /// Reuses `buf` (cleared), so a hot loop serialises without allocating.
    pub fn with_buffer(mut buf: Vec<u8>) -> Self {
        buf.clear();
        buf.extend_from_slice(&CDR_LE);
        buf.extend_from_slice(&[0, 0]);
        Self { buf }
    }

    pub fn into_bytes(self) -> Vec<u8> {
        self.buf
    }

    pub fn as_bytes(&self) -> &[u8] {
        &self.buf
    }

    fn align(&mut self, n: usize) {
        let body = self.buf.len() - ENCAPSULATION_LEN;
        let pad = (n - body % n) % n;
        self.buf.resize(self.buf.len() + pad, 0);
    }

    pub fn u32(&mut self, v: u32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    pub fn i32(&mut self, v: i32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    pub fn f64(&mut self, v: f64) {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    /// Sequence and string lengths are `u32` on the wire; a longer one cannot be a ROS
    /// message, and the count is saturated rather than wrapped (the reader then fails).
    fn len(&mut self, n: usize) {
        self.u32(u32::try_from(n).unwrap_or(u32::MAX));
    }

    pub fn string(&mut self, s: &str) {
        self.len(s.len() + 1);
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
    }

    pub fn f64_seq(&mut self, v: &[f64]) {
        self.len(v.len());
        if !v.is_empty() {
            self.align(8);
        }
        for x in v {
            self.buf.extend_from_slice(&x.to_le_bytes());
        }
    }

    pub fn string_seq(&mut self, v: &[String]) {
        self.len(v.len());
        for s in v {
            self.string(s);
        }
    }
}

/// CDR deserialiser over one message's bytes (either byte order).
#[derive(Debug, Clone)]
pub struct CdrReader<'a> {
    body: &'a [u8],
    pos: usize,
    big_endian: bool,
}

impl<'a> CdrReader<'a> {
    /// Checks the encapsulation header; trailing bytes after the last field are allowed
    /// (DDS pads payloads to 4 bytes).
    pub fn new(bytes: &'a [u8]) -> Result<Self, CdrError> {
        let (header, body) = bytes
            .split_at_checked(ENCAPSULATION_LEN)
            .ok_or(CdrError::NoHeader { len: bytes.len() })?;
        let big_endian = match [header[0], header[1]] {
            CDR_LE => false,
            CDR_BE => true,
            [a, b] => return Err(CdrError::Encapsulation(a, b)),
        };
        Ok(Self {
            body,
            pos: 0,
            big_endian,
        })
    }

    fn take(&mut self, n: usize, what: &'static str) -> Result<&'a [u8], CdrError> {
        let end = self.pos.checked_add(n);
        match end.and_then(|e| self.body.get(self.pos..e)) {
            Some(s) => {
                self.pos += n;
                Ok(s)
            }
            None => Err(CdrError::Truncated {
                what,
                offset: self.pos,
                need: n,
                len: self.body.len(),
            }),
        }
    }

    fn align(&mut self, n: usize, what: &'static str) -> Result<(), CdrError> {
        let pad = (n - self.pos % n) % n;
        self.take(pad, what).map(|_| ())
    }

    fn array<const N: usize>(&mut self, what: &'static str) -> Result<[u8; N], CdrError> {
        self.align(N, what)?;
        let mut out = [0u8; N];
        out.copy_from_slice(self.take(N, what)?);
        if self.big_endian {
            out.reverse();
        }
        Ok(out)
    }

    pub fn u32(&mut self, what: &'static str) -> Result<u32, CdrError> {
        self.array::<4>(what).map(u32::from_le_bytes)
    }

    pub fn i32(&mut self, what: &'static str) -> Result<i32, CdrError> {
        self.array::<4>(what).map(i32::from_le_bytes)
    }

    pub fn f64(&mut self, what: &'static str) -> Result<f64, CdrError> {
        self.array::<8>(what).map(f64::from_le_bytes)
    }

    pub fn string(&mut self, what: &'static str) -> Result<String, CdrError> {
        let len = self.u32(what)? as usize;
        let offset = self.pos;
        // Some serialisers write an empty string as length 0 with no NUL.
        if len == 0 {
            return Ok(String::new());
        }
        let bytes = self.take(len, what)?;
        let (text, nul) = bytes.split_at(len - 1);
        if nul != [0] {
            return Err(CdrError::Unterminated { offset });
        }
        std::str::from_utf8(text)
            .map(str::to_owned)
            .map_err(|_| CdrError::NotUtf8 { offset })
    }

    /// A sequence count, refused before allocating if the bytes left cannot hold it.
    fn count(&mut self, min_elem_size: usize, what: &'static str) -> Result<usize, CdrError> {
        let n = self.u32(what)? as usize;
        let left = self.body.len().saturating_sub(self.pos);
        if n.saturating_mul(min_elem_size) > left {
            return Err(CdrError::Truncated {
                what,
                offset: self.pos,
                need: n.saturating_mul(min_elem_size),
                len: self.body.len(),
            });
        }
        Ok(n)
    }

    pub fn f64_seq(&mut self, what: &'static str) -> Result<Vec<f64>, CdrError> {
        let n = self.count(8, what)?;
        (0..n).map(|_| self.f64(what)).collect()
    }

    pub fn string_seq(&mut self, what: &'static str) -> Result<Vec<String>, CdrError> {
        let n = self.count(4, what)?;
        (0..n).map(|_| self.string(what)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn aligns_relative_to_the_body() {
        let mut w = CdrWriter::new();
        w.u32(7);
        w.f64(1.0);
        let b = w.into_bytes();
        // header 4 + u32 4 + pad 4 (body offset 4 → 8) + f64 8
        assert_eq!(b.len(), 4 + 4 + 4 + 8);
        assert_eq!(&b[8..12], &[0, 0, 0, 0]);
        let mut r = CdrReader::new(&b).unwrap();
        assert_eq!(r.u32("a").unwrap(), 7);
        assert_eq!(r.f64("b").unwrap(), 1.0);
    }

    #[test]
    fn reads_big_endian() {
        let mut b = vec![0, 0, 0, 0];
        b.extend_from_slice(&5u32.to_be_bytes());
        b.extend_from_slice(&[0; 4]);
        b.extend_from_slice(&2.5f64.to_be_bytes());
        let mut r = CdrReader::new(&b).unwrap();
        assert_eq!(r.u32("a").unwrap(), 5);
        assert_eq!(r.f64("b").unwrap(), 2.5);
    }

    #[test]
    fn refuses_bad_input() {
        assert!(matches!(
            CdrReader::new(&[0, 1]),
            Err(CdrError::NoHeader { len: 2 })
        ));
        assert!(matches!(
            CdrReader::new(&[0, 7, 0, 0]),
            Err(CdrError::Encapsulation(0, 7))
        ));
        // A sequence claiming 1e9 doubles is refused before allocating.
        let mut b = vec![0, 1, 0, 0];
        b.extend_from_slice(&1_000_000_000u32.to_le_bytes());
        let mut r = CdrReader::new(&b).unwrap();
        assert!(matches!(
            r.f64_seq("x"),
            Err(CdrError::Truncated { what: "x", .. })
        ));
        // A string without its NUL.
        let mut b = vec![0, 1, 0, 0];
        b.extend_from_slice(&2u32.to_le_bytes());
        b.extend_from_slice(b"ab");
        let mut r = CdrReader::new(&b).unwrap();
        assert!(matches!(
            r.string("s"),
            Err(CdrError::Unterminated { offset: 4 })
        ));
    }
}
