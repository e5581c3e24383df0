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
