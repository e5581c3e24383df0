//! Reading ROS 2 MCAP bags: one `.mcap` file, or a rosbag2 directory (`metadata.yaml`
//! and its `.mcap` files, read in the order the metadata lists them).
//!
//! A bag is read whole or not at all: a file that is truncated (no footer or end magic,
//! a record cut short), fails a CRC, has bytes after its end magic, or whose data section
//! disagrees with its summary's message counts is refused with an error naming the file
//! and what failed, and nothing that preceded the damage is returned. A measurement
//! silently computed on part of a session is worse than none; `mcap recover` salvages a
//! damaged file when that is really wanted.
//!
//! Chunks may be uncompressed (rosbag2's default MCAP preset, without chunk CRCs, which
//! are then skipped; this crate's writer), zstd (rosbag2's `zstd_fast`/`zstd_small`
//! presets, `mcap compress`) or lz4; any other chunk compression is refused up front with
//! [`BagError::UnsupportedCompression`]. rosbag2's own file- and message-level compression
//! (`compression_mode` in `metadata.yaml`, files named `*.mcap.zstd`) wraps the MCAP
//! rather than its chunks and is refused with a [`BagError::Metadata`] naming the mode.
//!
//! Files are streamed, so memory follows what is decoded, not the size of the bag. Every
//! length or count the file states is checked against the bytes present before anything is
//! allocated for it: the summary's CRC is checked before any of its numbers is used (and
//! message counts only ever compare, never size a buffer); each summary chunk index must
//! lie inside the data section and decompress at most [`MAX_COMPRESSION_RATIO`] times its
//! compressed size; no read request goes past the end of the file; and no record may be
//! longer than the largest chunk the summary indexes (compressed or not) or the summary
//! itself (the file's length when it has no chunk index); and every string a record
//! declares must fit in the record before it is parsed (`super::records`). So beyond the
//! decoded messages, reading a file takes at most about 4x its largest chunk (its
//! compressed bytes buffered twice over while read, and one decompressed copy) plus a
//! 1 MiB read buffer and the summary; a damaged chunk size, record length or string length
//! is refused as [`BagError::Corrupt`] rather than allocated.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::fs::File;
use std::io::{BufReader, Read, Seek};
use std::path::{Path, PathBuf};

use std::borrow::Cow;

use mcap::read::{ChannelAccumulator, Summary};
use mcap::records::Record;
use mcap::sans_io::{
    LinearReadEvent, LinearReader, LinearReaderOptions, SummaryReadEvent, SummaryReader,
    SummaryReaderOptions,
};
use mcap::{Channel, McapError};

use super::error::BagError;
use super::records::check_lengths;
use crate::msgs::{from_cdr, RosMessage};

/// One topic of a bag, as its summary (or its messages) describe it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TopicInfo {
    /// The topic name, e.g. `/tracking/femur`.
    pub topic: String,
    /// The schema name, e.g. `geometry_msgs/msg/PoseStamped` (empty without a schema).
    pub type_name: String,
    /// The schema's encoding, `ros2msg` or `ros2idl` for ROS 2 (empty without a schema).
    pub schema_encoding: String,
    /// The channel's message encoding, `cdr` for ROS 2.
    pub message_encoding: String,
    /// Messages on the topic over all files, when every file has statistics.
    pub message_count: Option<u64>,
}

/// A decoded message with the time the recorder logged it.
#[derive(Debug, Clone, PartialEq)]
pub struct Stamped<M> {
    /// The MCAP log time: when the recorder received the message, ns.
    pub log_time_ns: u64,
    /// The decoded message.
    pub message: M,
}

/// One file of a bag with its summary (read first: it is where truncation shows).
struct BagFile {
    path: PathBuf,
    len: u64,
    summary: Option<Summary>,
    /// The longest record the data section may hold (see the module doc).
    record_limit: u64,
}

/// The most a chunk may expand when decompressed. lz4 cannot exceed 255:1; zstd can, but
/// only on degenerate data (long runs of one byte), never on recorded messages, whose
/// chunks compress a few times at most.
pub const MAX_COMPRESSION_RATIO: u64 = 1024;

/// The footer record (opcode, length, summary start, summary offset start, CRC) and the
/// end magic.
const FOOTER_AND_MAGIC: u64 = 1 + 8 + 8 + 8 + 4 + 8;

/// The `.mcap` files of `path`, in reading order.
pub fn bag_files(path: &Path) -> Result<Vec<PathBuf>, BagError> {
    let meta = std::fs::metadata(path).map_err(|source| io_error(path, source))?;
    if meta.is_file() {
        return Ok(vec![path.to_owned()]);
    }
    let metadata_yaml = path.join("metadata.yaml");
    if metadata_yaml.is_file() {
        if let Some(files) = files_from_metadata(path, &metadata_yaml)? {
            return Ok(files);
        }
    }
    let entries = std::fs::read_dir(path).map_err(|source| io_error(path, source))?;
    let mut files = Vec::new();
    for entry in entries {
        let entry = entry.map_err(|source| io_error(path, source))?;
        let p = entry.path();
        if p.extension().is_some_and(|e| e == "mcap") && p.is_file() {
            files.push(p);
        }
    }
    if files.is_empty() {
        return Err(BagError::NotABag {
            path: path.display().to_string(),
            reason: "a directory without .mcap files".into(),
        });
    }
    // rosbag2 names its splits <name>_0.mcap, <name>_1.mcap, …: shorter names first
    // keeps _2 before _10.
    files.sort_by(|a, b| {
        let (a, b) = (a.as_os_str(), b.as_os_str());
        a.len().cmp(&b.len()).then_with(|| a.cmp(b))
    });
    Ok(files)
}

/// `relative_file_paths` of a rosbag2 `metadata.yaml`; `None` if it lists none.
fn files_from_metadata(dir: &Path, yaml: &Path) -> Result<Option<Vec<PathBuf>>, BagError> {
    let text = std::fs::read_to_string(yaml).map_err(|source| io_error(yaml, source))?;
    let bad = |reason: String| BagError::Metadata {
        path: yaml.display().to_string(),
        reason,
    };
    let doc: serde_yaml_ng::Value =
        serde_yaml_ng::from_str(&text).map_err(|e| bad(format!("not YAML: {e}")))?;
    let info = doc
        .get("rosbag2_bagfile_information")
        .ok_or_else(|| bad("no 'rosbag2_bagfile_information' mapping".into()))?;
    if let Some(storage) = info.get("storage_identifier").and_then(|v| v.as_str()) {
        if storage != "mcap" {
            return Err(bad(format!(
                "storage '{storage}' is not read, only 'mcap' (convert with `ros2 bag convert`)"
            )));
        }
    }
    if let Some(mode) = info.get("compression_mode").and_then(|v| v.as_str()) {
        if !mode.is_empty() && !mode.eq_ignore_ascii_case("none") {
            let format = info
                .get("compression_format")
                .and_then(|v| v.as_str())
                .unwrap_or("?");
            return Err(bad(format!(
                "rosbag2 compression_mode '{mode}' ({format}) is not read: it compresses the \
                 {} rather than MCAP chunks; rewrite the bag with `ros2 bag convert` to \
                 compression_mode none (storage_preset_profile zstd_fast, which compresses \
                 chunks, is read)",
                if mode.eq_ignore_ascii_case("message") {
                    "messages"
                } else {
                    "files"
                }
            )));
        }
    }
    let Some(list) = info
        .get("relative_file_paths")
        .and_then(|v| v.as_sequence())
    else {
        return Ok(None);
    };
    let mut files = Vec::with_capacity(list.len());
    for entry in list {
        let name = entry
            .as_str()
            .ok_or_else(|| bad("relative_file_paths holds a non-string entry".into()))?;
        // Old rosbag2 releases prefixed the bag directory's own name.
        let direct = dir.join(name);
        let flat = Path::new(name).file_name().map(|f| dir.join(f));
        let found = match flat {
            Some(f) if !direct.is_file() && f.is_file() => f,
            _ => direct,
        };
        if !found.is_file() {
            return Err(bad(format!(
                "lists {name}, which is not in {}",
                dir.display()
            )));
        }
        files.push(found);
    }
    Ok((!files.is_empty()).then_some(files))
}

fn open_files(path: &Path) -> Result<Vec<BagFile>, BagError> {
    bag_files(path)?
        .into_iter()
        .map(|p| {
            let mut file = File::open(&p).map_err(|source| io_error(&p, source))?;
            let len = file
                .metadata()
                .map_err(|source| io_error(&p, source))?
                .len();
            let what = "reading the footer and summary";
            let summary_len = check_summary(&mut file, len).map_err(|e| match e {
                SummaryFault::Mcap(e) => mcap_error(&p, what, e),
                SummaryFault::Bad(detail) => BagError::Corrupt {
                    path: p.display().to_string(),
                    what: what.to_owned(),
                    detail,
                },
            })?;
            let summary = match summary_len {
                Some(summary_len) => read_summary(&mut file, len, summary_len)
                    .map_err(|e| mcap_error(&p, what, e))?,
                None => None,
            };
            let record_limit = match &summary {
                Some(s) => record_limit(s, len, summary_len.unwrap_or(len)).map_err(|detail| {
                    BagError::Corrupt {
                        path: p.display().to_string(),
                        what: "checking the summary's chunk indexes".to_owned(),
                        detail,
                    }
                })?,
                None => len,
            };
            if let Some(s) = &summary {
                if let Some(ci) = s
                    .chunk_indexes
                    .iter()
                    .find(|c| !matches!(c.compression.as_str(), "" | "zstd" | "lz4"))
                {
                    return Err(BagError::UnsupportedCompression {
                        path: p.display().to_string(),
                        compression: ci.compression.clone(),
                    });
                }
            }
            Ok(BagFile {
                path: p,
                len,
                summary,
                record_limit,
            })
        })
        .collect()
}

enum SummaryFault {
    Mcap(McapError),
    Bad(String),
}

impl From<std::io::Error> for SummaryFault {
    fn from(e: std::io::Error) -> Self {
        Self::Mcap(McapError::Io(e))
    }
}

/// Checks the footer and the summary's CRC, which covers the summary section and the
/// footer up to the CRC field; returns the summary section's length (`None`: the file
/// has no summary). A summary is then only parsed once it is known intact (or written
/// without a CRC), so a damaged count or length in it cannot size anything.
fn check_summary(file: &mut File, len: u64) -> Result<Option<u64>, SummaryFault> {
    use std::io::SeekFrom;
    // The start magic, a header record (at least opcode, length, two empty strings) and
    // the footer with the end magic.
    if len < 8 + 9 + 8 + FOOTER_AND_MAGIC {
        return Err(SummaryFault::Mcap(McapError::UnexpectedEof));
    }
    let footer_start = len - FOOTER_AND_MAGIC;
    let mut footer = [0u8; FOOTER_AND_MAGIC as usize];
    file.seek(SeekFrom::Start(footer_start))?;
    file.read_exact(&mut footer)?;
    if footer[29..] != mcap::MAGIC[..] {
        return Err(SummaryFault::Mcap(McapError::BadMagic));
    }
    let u64_at = |i: usize| {
        let mut b = [0u8; 8];
        b.copy_from_slice(&footer[i..i + 8]);
        u64::from_le_bytes(b)
    };
    if footer[0] != 0x02 || u64_at(1) != 20 {
        return Err(SummaryFault::Bad(
            "the footer record before the end magic is malformed".into(),
        ));
    }
    let summary_start = u64_at(9);
    let summary_offset_start = u64_at(17);
    let saved_crc = u32::from_le_bytes([footer[25], footer[26], footer[27], footer[28]]);
    if summary_start == 0 {
        return Ok(None);
    }
    if summary_start < 8 + 9 || summary_start > footer_start {
        return Err(SummaryFault::Bad(format!(
            "the footer puts the summary at byte {summary_start}, outside the file's \
             {footer_start} bytes before the footer"
        )));
    }
    if summary_offset_start != 0 && !(summary_start..=footer_start).contains(&summary_offset_start)
    {
        return Err(SummaryFault::Bad(format!(
            "the footer puts the summary offsets at byte {summary_offset_start}, outside the \
             summary (bytes {summary_start} to {footer_start})"
        )));
    }
    // The summary's bytes, which lie inside the file (checked above), in memory: the CRC
    // and then every record's strings are checked before the summary reader parses them.
    let mut summary = vec![0u8; usize::try_from(footer_start - summary_start).unwrap_or(0)];
    file.seek(SeekFrom::Start(summary_start))?;
    file.read_exact(&mut summary)?;
    if saved_crc != 0 {
        let mut hasher = crc32fast::Hasher::new();
        hasher.update(&summary);
        hasher.update(&footer[..25]);
        let calculated = hasher.finalize();
        if calculated != saved_crc {
            return Err(SummaryFault::Mcap(McapError::BadSummaryCrc {
                saved: saved_crc,
                calculated,
            }));
        }
    }
    let mut rest = &summary[..];
    while !rest.is_empty() {
        let Some(head) = rest.get(..9) else {
            return Err(SummaryFault::Bad(
                "the summary ends inside a record header".into(),
            ));
        };
        let mut n = [0u8; 8];
        n.copy_from_slice(&head[1..9]);
        let n = u64::from_le_bytes(n);
        let body = usize::try_from(n)
            .ok()
            .and_then(|n| rest.get(9..9usize.checked_add(n)?))
            .ok_or_else(|| {
                SummaryFault::Bad(format!(
                    "a summary record of {n} bytes runs past the summary's end"
                ))
            })?;
        check_lengths(head[0], body)
            .map_err(|why| SummaryFault::Bad(format!("in the summary, {why}")))?;
        rest = &rest[9 + body.len()..];
    }
    Ok(Some(footer_start - summary_start))
}

/// The longest record the data section may hold: its largest indexed chunk (compressed or
/// decompressed), attachment or metadata record, or the summary (which repeats the data
/// section's schemas and channels); the whole file without a chunk index. Refuses chunk
/// indexes that point outside the data section or claim more than
/// [`MAX_COMPRESSION_RATIO`] expansion.
fn record_limit(summary: &Summary, len: u64, summary_len: u64) -> Result<u64, String> {
    if summary.chunk_indexes.is_empty() {
        return Ok(len);
    }
    let mut limit = summary_len.max(4096);
    for (i, c) in summary.chunk_indexes.iter().enumerate() {
        let end = c.chunk_start_offset.checked_add(c.chunk_length);
        if end.is_none_or(|end| end > len - FOOTER_AND_MAGIC) || c.compressed_size > c.chunk_length
        {
            return Err(format!(
                "chunk index {i} puts a {}-byte chunk at byte {}, past the data section",
                c.chunk_length, c.chunk_start_offset
            ));
        }
        if c.uncompressed_size
            > c.compressed_size
                .saturating_mul(MAX_COMPRESSION_RATIO)
                .max(4096)
        {
            return Err(format!(
                "chunk index {i} claims {} bytes decompressed from {} compressed, more than \
                 {MAX_COMPRESSION_RATIO} times as many",
                c.uncompressed_size, c.compressed_size
            ));
        }
        limit = limit.max(c.chunk_length).max(c.uncompressed_size);
    }
    for a in &summary.attachment_indexes {
        limit = limit.max(a.length.min(len));
    }
    for m in &summary.metadata_indexes {
        limit = limit.max(m.length.min(len));
    }
    Ok(limit.min(len.saturating_mul(MAX_COMPRESSION_RATIO)))
}

fn read_summary(file: &mut File, len: u64, summary_len: u64) -> Result<Option<Summary>, McapError> {
    let mut reader = SummaryReader::new_with_options(
        SummaryReaderOptions::default()
            .with_file_size(len)
            .with_record_length_limit(usize::try_from(summary_len).unwrap_or(usize::MAX)),
    );
    while let Some(event) = reader.next_event() {
        match event? {
            SummaryReadEvent::ReadRequest(n) => {
                let read = file.read(reader.insert(n))?;
                reader.notify_read(read);
            }
            SummaryReadEvent::SeekRequest(to) => {
                let pos = file.seek(to)?;
                reader.notify_seeked(pos);
            }
        }
    }
    Ok(reader.finish())
}

/// Every topic of the bag at `path` (all files merged), sorted by name.
pub fn topics(path: &Path) -> Result<Vec<TopicInfo>, BagError> {
    let files = open_files(path)?;
    let mut out: BTreeMap<String, TopicInfo> = BTreeMap::new();
    let all_have_stats = files
        .iter()
        .all(|f| f.summary.as_ref().is_some_and(|s| s.stats.is_some()));
    for f in &files {
        let Some(summary) = &f.summary else { continue };
        for channel in summary.channels.values() {
            let count = summary
                .stats
                .as_ref()
                .and_then(|s| s.channel_message_counts.get(&channel.id).copied())
                .unwrap_or(0);
            let info = out
                .entry(channel.topic.clone())
                .or_insert_with(|| topic_info(channel));
            if all_have_stats {
                *info.message_count.get_or_insert(0) += count;
            }
        }
    }
    Ok(out.into_values().collect())
}

fn topic_info(channel: &Channel<'_>) -> TopicInfo {
    let (type_name, schema_encoding) = match &channel.schema {
        Some(s) => (s.name.clone(), s.encoding.clone()),
        None => (String::new(), String::new()),
    };
    TopicInfo {
        topic: channel.topic.clone(),
        type_name,
        schema_encoding,
        message_encoding: channel.message_encoding.clone(),
        message_count: None,
    }
}

/// ROS 1-style names (`pkg/Type`) as the `pkg/msg/Type` rosbag2 uses.
fn normalised_type(name: &str) -> String {
    let mut parts = name.split('/');
    match (parts.next(), parts.next(), parts.next()) {
        (Some(pkg), Some(ty), None) => format!("{pkg}/msg/{ty}"),
        _ => name.to_owned(),
    }
}

/// Refuses a channel that does not carry `M` as CDR.
fn check_channel<M: RosMessage>(channel: &Channel<'_>) -> Result<(), BagError> {
    let topic = || channel.topic.clone();
    let Some(schema) = &channel.schema else {
        return Err(BagError::WrongType {
            topic: topic(),
            found: "(no schema)".into(),
            expected: M::TYPE_NAME.into(),
        });
    };
    if normalised_type(&schema.name) != M::TYPE_NAME {
        return Err(BagError::WrongType {
            topic: topic(),
            found: schema.name.clone(),
            expected: M::TYPE_NAME.into(),
        });
    }
    if channel.message_encoding != "cdr" {
        return Err(BagError::WrongMessageEncoding {
            topic: topic(),
            found: channel.message_encoding.clone(),
        });
    }
    if schema.encoding != "ros2msg" && schema.encoding != "ros2idl" {
        return Err(BagError::WrongSchemaEncoding {
            topic: topic(),
            found: schema.encoding.clone(),
        });
    }
    Ok(())
}

/// All messages of one topic, sorted by log time.
///
/// ```
/// use leg_dh::bag::{read_topic, BagWriter, Header, PoseStamped};
///
/// # fn main() -> Result<(), Box<dyn std::error::Error>> {
/// let path = std::env::temp_dir().join(format!("leg_dh_doc_read_{}.mcap", std::process::id()));
/// let mut bag = BagWriter::create(&path)?;
/// let femur = bag.add_topic::<PoseStamped>("/tracking/femur")?;
/// // Written out of log-time order: reading sorts them.
/// for (t, x) in [(2_000_u64, 0.2), (1_000, 0.1)] {
///     let header = Header::from_nanos(t as i64, "tracker");
///     bag.write(femur, t, &PoseStamped::new(header, [x, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]))?;
/// }
/// bag.finish()?;
///
/// let poses = read_topic::<PoseStamped>(&path, "/tracking/femur");
/// std::fs::remove_file(&path)?;
/// let poses = poses?;
/// assert_eq!(poses.len(), 2);
/// assert_eq!(poses[0].log_time_ns, 1_000);
/// assert_eq!(poses[0].message.position(), [0.1, 0.0, 0.0]);
/// assert_eq!(poses[1].message.header.frame_id, "tracker");
/// # Ok(())
/// # }
/// ```
pub fn read_topic<M: RosMessage>(path: &Path, topic: &str) -> Result<Vec<Stamped<M>>, BagError> {
    let mut out = read_unique::<M>(path, &[topic])?;
    Ok(out.pop().unwrap_or_default())
}

/// All messages of several topics of one type in one pass, one `Vec` per topic in the
/// order given (a topic named twice comes back twice), each sorted by log time (stable:
/// equal times keep file order).
pub fn read_topics<M: RosMessage + Clone>(
    path: &Path,
    topics: &[&str],
) -> Result<Vec<Vec<Stamped<M>>>, BagError> {
    let mut unique: Vec<&str> = Vec::with_capacity(topics.len());
    for t in topics {
        if !unique.contains(t) {
            unique.push(t);
        }
    }
    let mut read = read_unique::<M>(path, &unique)?;
    if unique.len() == topics.len() {
        return Ok(read);
    }
    let mut out = Vec::with_capacity(topics.len());
    for (i, t) in topics.iter().enumerate() {
        let slot = unique.iter().position(|u| u == t).unwrap_or(0);
        let last_use = !topics[i + 1..].contains(t);
        out.push(if last_use {
            std::mem::take(&mut read[slot])
        } else {
            read[slot].clone()
        });
    }
    Ok(out)
}

fn read_unique<M: RosMessage>(
    path: &Path,
    topics: &[&str],
) -> Result<Vec<Vec<Stamped<M>>>, BagError> {
    let files = open_files(path)?;
    let slot_of = |topic: &str| topics.iter().position(|t| *t == topic);
    let mut out: Vec<Vec<Stamped<M>>> = topics.iter().map(|_| Vec::new()).collect();
    let mut present: BTreeSet<String> = BTreeSet::new();
    let mut found = vec![false; topics.len()];

    // With summaries, refuse a missing topic or a wrong type before reading any data.
    let all_summarised = files.iter().all(|f| f.summary.is_some());
    for summary in files.iter().filter_map(|f| f.summary.as_ref()) {
        for channel in summary.channels.values() {
            present.insert(channel.topic.clone());
            if let Some(slot) = slot_of(&channel.topic) {
                check_channel::<M>(channel)?;
                found[slot] = true;
            }
        }
    }
    if all_summarised {
        missing_topic(path, topics, &found, &present)?;
    }

    for f in &files {
        scan_file::<M>(f, &slot_of, &mut out, &mut found, &mut present, topics)?;
    }
    missing_topic(path, topics, &found, &present)?;

    for messages in &mut out {
        if !messages.is_sorted_by_key(|m| m.log_time_ns) {
            messages.sort_by_key(|m| m.log_time_ns);
        }
    }
    Ok(out)
}

fn missing_topic(
    path: &Path,
    topics: &[&str],
    found: &[bool],
    present: &BTreeSet<String>,
) -> Result<(), BagError> {
    match found.iter().position(|f| !f) {
        Some(i) => Err(BagError::MissingTopic {
            topic: topics[i].to_owned(),
            bag: path.display().to_string(),
            present: if present.is_empty() {
                "(none)".into()
            } else {
                present.iter().cloned().collect::<Vec<_>>().join(", ")
            },
        }),
        None => Ok(()),
    }
}

/// Streams one file, decoding the messages of the wanted topics into `out`.
fn scan_file<M: RosMessage>(
    f: &BagFile,
    slot_of: &dyn Fn(&str) -> Option<usize>,
    out: &mut [Vec<Stamped<M>>],
    found: &mut [bool],
    present: &mut BTreeSet<String>,
    topics: &[&str],
) -> Result<(), BagError> {
    let file = File::open(&f.path).map_err(|source| io_error(&f.path, source))?;
    let options = LinearReaderOptions::default()
        .with_validate_chunk_crcs(true)
        .with_validate_data_section_crc(true)
        .with_validate_summary_section_crc(true)
        .with_check_finishes_after_end_magic(true)
        // Whole chunks are decompressed and CRC-checked before their records are walked,
        // so a damaged length inside a chunk is a CRC error, not a read past the chunk.
        .with_prevalidate_chunk_crcs(true)
        .with_record_length_limit(usize::try_from(f.record_limit).unwrap_or(usize::MAX));
    let mut reader = BoundedReader {
        source: BufReader::with_capacity(1 << 20, file),
        reader: LinearReader::new_with_options(options.with_emit_chunks(false)),
        channels: ChannelAccumulator::default(),
        remaining: f.len,
    };
    // Channel id → wanted slot, decided (and type-checked) at its first message.
    let mut slots: HashMap<u16, Option<usize>> = HashMap::new();
    let mut counts: HashMap<u16, u64> = HashMap::new();
    let path = || f.path.display().to_string();
    while let Some(message) = reader.next_message() {
        let message = message.map_err(|e| match e {
            ReadFault::File(source) => io_error(&f.path, source),
            // Here an I/O error is the decompressor's or the record parser's (lz4 and binrw
            // report through `std::io`): damaged bytes, not a failing disk.
            ReadFault::Mcap(McapError::Io(source))
                if source.kind() != std::io::ErrorKind::UnexpectedEof =>
            {
                BagError::Corrupt {
                    path: path(),
                    what: "reading messages".to_owned(),
                    detail: format!("a chunk or record does not decode: {source}"),
                }
            }
            ReadFault::Mcap(e) => mcap_error(&f.path, "reading messages", e),
            ReadFault::Record(why) => BagError::Corrupt {
                path: path(),
                what: "reading messages".to_owned(),
                detail: why,
            },
        })?;
        let channel = &message.channel;
        let slot = match slots.get(&channel.id) {
            Some(s) => *s,
            None => {
                present.insert(channel.topic.clone());
                let s = slot_of(&channel.topic);
                if let Some(i) = s {
                    check_channel::<M>(channel)?;
                    found[i] = true;
                }
                slots.insert(channel.id, s);
                s
            }
        };
        let Some(slot) = slot else { continue };
        *counts.entry(channel.id).or_insert(0) += 1;
        let decoded = from_cdr::<M>(&message.data).map_err(|source| BagError::Decode {
            topic: topics[slot].to_owned(),
            index: out[slot].len(),
            log_time_ns: message.log_time,
            path: path(),
            source,
        })?;
        out[slot].push(Stamped {
            log_time_ns: message.log_time,
            message: decoded,
        });
    }
    // The summary's statistics must agree with what the data section held.
    if let Some(stats) = f.summary.as_ref().and_then(|s| s.stats.as_ref()) {
        for (id, slot) in &slots {
            let (Some(slot), Some(expected)) = (slot, stats.channel_message_counts.get(id)) else {
                continue;
            };
            let got = counts.get(id).copied().unwrap_or(0);
            if got != *expected {
                return Err(BagError::Corrupt {
                    path: path(),
                    what: format!("topic {}", topics[*slot]),
                    detail: format!(
                        "the summary counts {expected} messages, the data section holds {got}"
                    ),
                });
            }
        }
    }
    Ok(())
}

/// The messages of one file, never asking the file for more than it holds: the reader
/// allocates each read request before it is filled, so a request past the end of the file
/// (a damaged length) is cut to what is left, and then reads as the end of the file. Each
/// record's strings are checked against the record ([`check_lengths`]) before it is
/// parsed; schemas and channels are kept as `mcap`'s own message reader keeps them.
struct BoundedReader<R> {
    source: R,
    reader: LinearReader,
    channels: ChannelAccumulator<'static>,
    remaining: u64,
}

enum ReadFault {
    /// Reading the file itself failed.
    File(std::io::Error),
    Mcap(McapError),
    /// A record whose strings run past it.
    Record(String),
}

impl<R: Read> BoundedReader<R> {
    fn next_message(&mut self) -> Option<Result<mcap::Message<'static>, ReadFault>> {
        loop {
            match self.reader.next_event()? {
                Ok(LinearReadEvent::ReadRequest(need)) => {
                    let n = usize::try_from(self.remaining).map_or(need, |r| need.min(r));
                    let read = if n == 0 {
                        0
                    } else {
                        loop {
                            match self.source.read(self.reader.insert(n)) {
                                Ok(read) => break read,
                                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                                Err(e) => return Some(Err(ReadFault::File(e))),
                            }
                        }
                    };
                    self.remaining = self.remaining.saturating_sub(read as u64);
                    self.reader.notify_read(read);
                }
                // The summary after the data section repeats the schemas and channels; a
                // repeat must be identical, which the accumulator checks.
                Ok(LinearReadEvent::Record { opcode, data }) => {
                    if let Err(why) = check_lengths(opcode, data) {
                        return Some(Err(ReadFault::Record(why)));
                    }
                    let added = match mcap::parse_record(opcode, data) {
                        Err(e) => Err(e),
                        Ok(Record::Schema { header, data }) => {
                            self.channels.add_schema_from_slice(header, &data)
                        }
                        Ok(Record::Channel(channel)) => self.channels.add_channel(channel),
                        Ok(Record::Message { header, data }) => {
                            return Some(match self.channels.get(header.channel_id) {
                                None => Err(ReadFault::Mcap(McapError::UnknownChannel(
                                    header.sequence,
                                    header.channel_id,
                                ))),
                                Some(channel) => Ok(mcap::Message {
                                    channel,
                                    sequence: header.sequence,
                                    log_time: header.log_time,
                                    publish_time: header.publish_time,
                                    data: Cow::Owned(data.into_owned()),
                                }),
                            });
                        }
                        Ok(_) => Ok(()),
                    };
                    if let Err(e) = added {
                        return Some(Err(ReadFault::Mcap(e)));
                    }
                }
                Err(e) => return Some(Err(ReadFault::Mcap(e))),
            }
        }
    }
}

fn io_error(path: &Path, source: std::io::Error) -> BagError {
    BagError::Io {
        path: path.display().to_string(),
        source,
    }
}

fn mcap_error(path: &Path, what: &str, e: McapError) -> BagError {
    let detail = match e {
        McapError::UnsupportedCompression(compression) => {
            return BagError::UnsupportedCompression {
                path: path.display().to_string(),
                compression,
            }
        }
        McapError::Io(source) if source.kind() != std::io::ErrorKind::UnexpectedEof => {
            return io_error(path, source)
        }
        McapError::BadMagic => {
            "it does not start and end with the MCAP magic bytes (cut short while recording \
             or copying, or not an MCAP file)"
                .to_owned()
        }
        McapError::UnexpectedEof | McapError::Io(_) => {
            "it ends in the middle of a record (cut short)".to_owned()
        }
        other => other.to_string(),
    };
    BagError::Corrupt {
        path: path.display().to_string(),
        what: what.to_owned(),
        detail,
    }
}
