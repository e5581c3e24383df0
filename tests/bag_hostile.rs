//! Hostile bags: counts and lengths in a damaged file are checked before they size
//! anything, so the reader refuses the file with an error instead of aborting on a huge
//! allocation.

use std::path::Path;

use leg_dh::bag::{read_tracking, BagError, TrackingTopics};

fn tracking() -> TrackingTopics {
    TrackingTopics {
        pelvis: "/tracking/pelvis".into(),
        femur: "/tracking/femur".into(),
        tibia: "/tracking/tibia".into(),
    }
}

/// A 0.2 s `leg_dh simulate` bag rechunked with zstd (tests/python/bag_mutations.py),
/// with bit 7 of byte 12068 flipped: the high byte of the first channel's message count
/// in the summary's Statistics record, which then claims about 1.4e11 messages. Sizing
/// the result by that count aborted the process ("memory allocation of 206158430784
/// bytes failed").
#[test]
fn flipped_summary_message_count_is_refused_not_allocated() {
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/bag_zstd_summary_count_flip.mcap");
    let bytes = std::fs::read(&path).unwrap();
    // The flipped bit lies inside the summary section the footer points at.
    let footer = bytes.len() - 8 - 29;
    let summary_start = u64::from_le_bytes(bytes[footer + 9..footer + 17].try_into().unwrap());
    assert!((summary_start as usize..footer).contains(&12068));
    match read_tracking(&path, &tracking()) {
        Err(e @ BagError::Corrupt { .. }) => {
            let text = e.to_string();
            assert!(text.contains("bag_zstd_summary_count_flip.mcap"), "{text}");
            assert!(text.contains("Summary section CRC failed"), "{text}");
        }
        other => panic!("expected a corrupt-summary error, got {other:?}"),
    }
}

/// The same file with the bit restored reads whole: the damage, not the file, is refused.
#[test]
fn restored_bag_reads_every_message() {
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/bag_zstd_summary_count_flip.mcap");
    let mut bytes = std::fs::read(&path).unwrap();
    bytes[12068] ^= 0x80;
    let dir = std::env::temp_dir().join(format!("leg_dh_hostile_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let good = dir.join("restored.mcap");
    std::fs::write(&good, &bytes).unwrap();
    let streams = read_tracking(&good, &tracking()).unwrap();
    // 0.2 s at 30 Hz: six poses per body.
    assert_eq!(streams.pelvis.len(), 6);
    assert_eq!(streams.femur.len(), 6);
    assert_eq!(streams.tibia.len(), 6);
    std::fs::remove_dir_all(dir).unwrap();
}

/// A 0.2 s simulated bag rechunked with lz4, bit 1 of byte 1261 (inside the first chunk's
/// compressed bytes) flipped: the lz4 decoder's failure is damage in the file, reported as
/// such, not as an I/O error of the disk.
#[test]
fn undecodable_lz4_chunk_is_corrupt_not_io() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/bag_lz4_chunk_flip.mcap");
    match read_tracking(&path, &tracking()) {
        Err(e @ BagError::Corrupt { .. }) => {
            let text = e.to_string();
            assert!(text.contains("bag_lz4_chunk_flip.mcap"), "{text}");
            assert!(text.contains("does not decode: LZ4 error"), "{text}");
        }
        other => panic!("expected a corrupt-chunk error, got {other:?}"),
    }
}

/// Top-level records of an MCAP file: (opcode, start of the record, start of its body,
/// body length).
fn records(bytes: &[u8], from: usize, to: usize) -> Vec<(u8, usize, usize, usize)> {
    let mut out = Vec::new();
    let mut at = from;
    while at + 9 <= to {
        let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap()) as usize;
        out.push((bytes[at], at, at + 9, len));
        at += 9 + len;
    }
    out
}

fn crc(bytes: &[u8]) -> [u8; 4] {
    crc32fast::hash(bytes).to_le_bytes()
}

/// A simulated bag (uncompressed chunks, every CRC present) with the first Channel
/// record's topic length set to 4 GiB − 1, and every CRC over it recomputed: a crafted
/// file, not a damaged one. `in_summary`: the summary's copy of the channel, otherwise the
/// copy inside the first chunk of the data section.
fn crafted_channel(in_summary: bool) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "leg_dh_crafted_{}_{in_summary}",
        std::process::id()
    ));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("session.mcap");
    let options = leg_dh::sim::SimOptions {
        duration: 0.2,
        rate: 30.0,
        ..leg_dh::sim::SimOptions::default()
    };
    leg_dh::sim::simulate(options, &path).unwrap();
    let mut b = std::fs::read(&path).unwrap();
    let footer = b.len() - 8 - 29;
    let summary_start = u64::from_le_bytes(b[footer + 9..footer + 17].try_into().unwrap()) as usize;
    let max = u32::MAX.to_le_bytes();
    if in_summary {
        let (_, _, body, _) = *records(&b, summary_start, footer)
            .iter()
            .find(|r| r.0 == 0x04)
            .expect("a channel in the summary");
        b[body + 4..body + 8].copy_from_slice(&max);
        let sum = crc(&[&b[summary_start..footer], &b[footer..footer + 25]].concat());
        b[footer + 25..footer + 29].copy_from_slice(&sum);
    } else {
        let top = records(&b, 8, summary_start);
        let (_, _, chunk, _) = *top.iter().find(|r| r.0 == 0x06).expect("a chunk");
        // Chunk: start, end, uncompressed size, CRC at +24, compression "" at +28, records
        // length at +32, records from +40.
        assert_eq!(
            &b[chunk + 28..chunk + 32],
            &[0, 0, 0, 0],
            "an uncompressed chunk"
        );
        let n = u64::from_le_bytes(b[chunk + 32..chunk + 40].try_into().unwrap()) as usize;
        let inner = chunk + 40;
        let (_, _, body, _) = *records(&b, inner, inner + n)
            .iter()
            .find(|r| r.0 == 0x04)
            .expect("a channel in the first chunk");
        b[body + 4..body + 8].copy_from_slice(&max);
        let chunk_crc = crc(&b[inner..inner + n]);
        b[chunk + 24..chunk + 28].copy_from_slice(&chunk_crc);
        let (_, end, body, _) = *top.iter().find(|r| r.0 == 0x0F).expect("a data end record");
        let data_crc = crc(&b[..end]);
        b[body..body + 4].copy_from_slice(&data_crc);
    }
    std::fs::write(&path, &b).unwrap();
    path
}

/// The `mcap` crate's parser reserves a string's declared length before reading it, so
/// without the check these files make `replay` ask for 4 GiB for one topic name (under a
/// 1 GiB address-space limit: an abort, exit 134). Each must be refused by name before
/// any parsing.
#[test]
fn a_crafted_4_gib_string_is_refused_not_allocated() {
    for in_summary in [true, false] {
        let path = crafted_channel(in_summary);
        match read_tracking(&path, &tracking()) {
            Err(e @ BagError::Corrupt { .. }) => {
                let text = e.to_string();
                assert!(text.contains("topic needs 4294967295 bytes"), "{text}");
                assert!(text.contains("record 0x04"), "{text}");
            }
            other => panic!("in_summary {in_summary}: expected a corrupt-bag error, got {other:?}"),
        }
        let out_dir = path.with_file_name("out");
        let run = std::process::Command::new("sh")
            .arg("-c")
            .arg(format!(
                "ulimit -v 1048576; exec '{}' replay '{}' --out '{}' --no-plots",
                env!("CARGO_BIN_EXE_leg_dh"),
                path.display(),
                out_dir.display()
            ))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&run.stderr);
        assert_eq!(run.status.code(), Some(1), "in_summary {in_summary}: {err}");
        assert!(err.contains("topic needs 4294967295 bytes"), "{err}");
        std::fs::remove_dir_all(path.parent().unwrap()).unwrap();
    }
}
