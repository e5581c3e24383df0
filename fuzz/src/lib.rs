//! Shared pieces of the fuzz targets: the node's two CDR decode paths exactly as
//! ros2-client 0.12.1 on RustDDS 0.15.1 runs them, the framing that packs several inputs
//! into one fuzz input, and a scratch directory in tmpfs for the inputs that are paths.

use std::path::{Path, PathBuf};

use ros2_client::dds::rustdds::bytes::Bytes;
use ros2_client::dds::rustdds::no_key::DeserializerAdapter;
use ros2_client::dds::rustdds::serialization::deserialize_from_cdr_with_rep_id;
use ros2_client::dds::rustdds::{
    CDRDeserializerAdapter, RepresentationIdentifier, SerializedPayload,
};
use serde::de::DeserializeOwned;

/// A subscription's sample: RustDDS splits the DATA payload into the 4-byte header and
/// the value (`SerializedPayload::from_bytes`), keeps only the representations the
/// adapter supports (`SimpleDataReader::deserialize_with`), and `Subscription<M>`
/// decodes with `CDRDeserializerAdapter<M>`.
pub fn subscription_sample<M: DeserializeOwned + 'static>(bytes: &[u8]) -> Option<M> {
    let payload = SerializedPayload::from_bytes(&Bytes::copy_from_slice(bytes)).ok()?;
    let rep = <CDRDeserializerAdapter<M> as DeserializerAdapter<M>>::supported_encodings()
        .iter()
        .find(|r| **r == payload.representation_identifier)?;
    CDRDeserializerAdapter::<M>::from_bytes(&payload.value, *rep).ok()
}

/// A service request with `ServiceMapping::Enhanced` (the node's servers): the same
/// payload split, the service adapter's representations (plain CDR only), then
/// `RequestWrapper::unwrap`'s `deserialize_from_cdr_with_rep_id` of the whole value.
pub fn service_request<R: DeserializeOwned>(bytes: &[u8]) -> Option<R> {
    const SERVICE_REPS: [RepresentationIdentifier; 2] = [
        RepresentationIdentifier::CDR_BE,
        RepresentationIdentifier::CDR_LE,
    ];
    let payload = SerializedPayload::from_bytes(&Bytes::copy_from_slice(bytes)).ok()?;
    if !SERVICE_REPS.contains(&payload.representation_identifier) {
        return None;
    }
    deserialize_from_cdr_with_rep_id::<R>(&payload.value, payload.representation_identifier)
        .ok()
        .map(|(r, _)| r)
}

/// One record of a framed input: `[kind u8][dt_ms u8][len u16 LE][len bytes]`; a short
/// last record takes what is left.
pub struct Frame<'a> {
    pub kind: u8,
    pub dt_ms: u8,
    pub body: &'a [u8],
}

pub fn frames(mut data: &[u8]) -> impl Iterator<Item = Frame<'_>> {
    std::iter::from_fn(move || {
        if data.len() < 4 {
            return None;
        }
        let (kind, dt_ms) = (data[0], data[1]);
        let len = u16::from_le_bytes([data[2], data[3]]) as usize;
        let rest = &data[4..];
        let n = len.min(rest.len());
        let (body, tail) = rest.split_at(n);
        data = tail;
        Some(Frame { kind, dt_ms, body })
    })
}

/// Splits `data` at the first `sep` byte (the whole input and nothing if there is none).
pub fn split_once(data: &[u8], sep: u8) -> (&[u8], &[u8]) {
    match data.iter().position(|&b| b == sep) {
        Some(i) => (&data[..i], &data[i + 1..]),
        None => (data, &[]),
    }
}

/// A per-process directory under /dev/shm (tmpfs: no disk I/O per execution), emptied
/// before each use.
pub struct Scratch {
    dir: PathBuf,
}

impl Scratch {
    pub fn new(target: &str) -> Self {
        let base = if Path::new("/dev/shm").is_dir() {
            PathBuf::from("/dev/shm")
        } else {
            std::env::temp_dir()
        };
        let dir = base.join(format!("leg_dh_fuzz_{target}_{}", std::process::id()));
        Self { dir }
    }

    /// The directory, empty.
    pub fn fresh(&self) -> &Path {
        let _ = std::fs::remove_dir_all(&self.dir);
        std::fs::create_dir_all(&self.dir).expect("scratch directory in tmpfs");
        &self.dir
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}
