//! A check of every length-prefixed string inside an MCAP record against the record's own
//! bytes, run before the `mcap` crate parses the record. Its parser (binrw) reserves a
//! string's declared length (up to 4 GiB) before reading it, so an unchecked length in a
//! crafted record would size an allocation; the record itself is already bounded by the
//! file. Layouts: the MCAP specification's record formats (opcode, then the fields below).

/// Opcodes with strings (the rest hold fixed fields and byte runs only).
mod op {
    pub const HEADER: u8 = 0x01;
    pub const SCHEMA: u8 = 0x03;
    pub const CHANNEL: u8 = 0x04;
    pub const CHUNK: u8 = 0x06;
    pub const CHUNK_INDEX: u8 = 0x08;
    pub const ATTACHMENT: u8 = 0x09;
    pub const ATTACHMENT_INDEX: u8 = 0x0A;
    pub const METADATA: u8 = 0x0C;
    pub const METADATA_INDEX: u8 = 0x0D;
}

struct Fields<'a> {
    rest: &'a [u8],
    field: &'static str,
}

impl<'a> Fields<'a> {
    fn skip(&mut self, n: usize) -> Result<(), String> {
        if n > self.rest.len() {
            return Err(format!(
                "its {} needs {n} bytes where {} are left",
                self.field,
                self.rest.len()
            ));
        }
        self.rest = &self.rest[n..];
        Ok(())
    }

    fn u32_len(&mut self) -> Result<usize, String> {
        let Some(b) = self.rest.get(..4) else {
            return Err(format!("its {} has no length", self.field));
        };
        let n = u32::from_le_bytes([b[0], b[1], b[2], b[3]]);
        self.rest = &self.rest[4..];
        usize::try_from(n).map_err(|_| format!("its {} is {n} bytes long", self.field))
    }

    fn at(&mut self, field: &'static str) -> &mut Self {
        self.field = field;
        self
    }

    /// A u32 length and that many bytes.
    fn string(&mut self, field: &'static str) -> Result<(), String> {
        self.at(field);
        let n = self.u32_len()?;
        self.skip(n)
    }

    /// A map of strings: a u32 byte length, then key and value strings filling it.
    fn string_map(&mut self, field: &'static str) -> Result<(), String> {
        self.at(field);
        let n = self.u32_len()?;
        if n > self.rest.len() {
            return self.skip(n);
        }
        let mut map = Fields {
            rest: &self.rest[..n],
            field,
        };
        while !map.rest.is_empty() {
            map.string(field)?;
            map.string(field)?;
        }
        self.skip(n)
    }
}

/// `Err(why)` when a string in the record of `opcode` would run past `body`.
pub fn check_lengths(opcode: u8, body: &[u8]) -> Result<(), String> {
    let mut f = Fields {
        rest: body,
        field: "",
    };
    let r = match opcode {
        op::HEADER => f.string("profile").and_then(|_| f.string("library")),
        op::SCHEMA => f
            .at("id")
            .skip(2)
            .and_then(|_| f.string("name"))
            .and_then(|_| f.string("encoding")),
        op::CHANNEL => f
            .at("ids")
            .skip(4)
            .and_then(|_| f.string("topic"))
            .and_then(|_| f.string("message encoding"))
            .and_then(|_| f.string_map("metadata")),
        op::CHUNK => f
            .at("times, size and CRC")
            .skip(8 + 8 + 8 + 4)
            .and_then(|_| f.string("compression")),
        op::CHUNK_INDEX => f.at("offsets").skip(8 * 4).and_then(|_| {
            // The message index offsets: a u32 byte length and fixed-size entries.
            f.at("message index offsets");
            let n = f.u32_len()?;
            f.skip(n)?;
            f.at("message index length").skip(8)?;
            f.string("compression")
        }),
        op::ATTACHMENT => f
            .at("times")
            .skip(16)
            .and_then(|_| f.string("name"))
            .and_then(|_| f.string("media type")),
        op::ATTACHMENT_INDEX => f
            .at("offsets and times")
            .skip(8 * 5)
            .and_then(|_| f.string("name"))
            .and_then(|_| f.string("media type")),
        op::METADATA => f.string("name").and_then(|_| f.string_map("metadata")),
        op::METADATA_INDEX => f.at("offsets").skip(16).and_then(|_| f.string("name")),
        _ => Ok(()),
    };
    r.map_err(|why| format!("record 0x{opcode:02x} ({} bytes): {why}", body.len()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn string(s: &str) -> Vec<u8> {
        let mut v = (s.len() as u32).to_le_bytes().to_vec();
        v.extend_from_slice(s.as_bytes());
        v
    }

    /// A Channel record as the MCAP specification lays it out.
    fn channel(topic: &[u8], metadata: &[(&str, &str)]) -> Vec<u8> {
        let mut v = vec![1, 0, 1, 0];
        v.extend_from_slice(topic);
        v.extend(string("cdr"));
        let mut map = Vec::new();
        for (k, val) in metadata {
            map.extend(string(k));
            map.extend(string(val));
        }
        v.extend((map.len() as u32).to_le_bytes());
        v.extend(map);
        v
    }

    #[test]
    fn well_formed_records_pass() {
        let c = channel(
            &string("/tracking/pelvis"),
            &[("offered_qos_profiles", "- x")],
        );
        assert_eq!(check_lengths(op::CHANNEL, &c), Ok(()));
        let mut s = vec![1, 0];
        s.extend(string("geometry_msgs/msg/PoseStamped"));
        s.extend(string("ros2msg"));
        s.extend_from_slice(b"schema text, not length-prefixed here");
        assert_eq!(check_lengths(op::SCHEMA, &s), Ok(()));
        // A Message record (0x05) has no strings: anything goes.
        assert_eq!(check_lengths(0x05, &[0xff; 3]), Ok(()));
    }

    #[test]
    fn a_string_longer_than_its_record_is_refused_before_parsing() {
        // A 4 GiB topic name in a 40-byte record: binrw would reserve 4 GiB for it.
        let mut topic = u32::MAX.to_le_bytes().to_vec();
        topic.extend_from_slice(b"/tracking/pelvis");
        let c = channel(&topic, &[]);
        let err = check_lengths(op::CHANNEL, &c).unwrap_err();
        assert!(err.contains("topic needs 4294967295 bytes"), "{err}");
        // And inside the metadata map, whose own length fits.
        let mut map = string("key");
        map.extend(1_000_000u32.to_le_bytes());
        map.extend_from_slice(b"short");
        let mut c = vec![1, 0, 1, 0];
        c.extend(string("/t"));
        c.extend(string("cdr"));
        c.extend((map.len() as u32).to_le_bytes());
        c.extend(map);
        let err = check_lengths(op::CHANNEL, &c).unwrap_err();
        assert!(err.contains("metadata needs 1000000 bytes"), "{err}");
        // A schema cut inside its fixed id.
        assert!(check_lengths(op::SCHEMA, &[1]).is_err());
    }
}
