//! `leg_dh fk` on an arbitrary input stream (`fk::run` over a reader, which calls
//! `parse_vector` per line), anatomical or `--dh`, with each built-in procedure. The
//! output is one JSON object per non-empty, non-comment line.
#![no_main]

use leg_dh::cli::fk::{parse_vector, run};
use leg_dh::params::LegConfig;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&flags, input)) = data.split_first() else {
        return;
    };
    let config = LegConfig::builtin();
    let names: Vec<&String> = config.procedures.keys().collect();
    let procedure = match flags >> 1 {
        0 => None,
        i => Some(names[i as usize % names.len()].as_str()),
    };
    let dh = flags & 1 != 0;
    let mut out = Vec::new();
    match run(&config, procedure, dh, input, &mut out) {
        Ok(rejected) => {
            let text = std::str::from_utf8(&out).expect("JSON output is UTF-8");
            let lines: Vec<&str> = text.lines().collect();
            assert!(rejected <= lines.len());
            for l in &lines {
                let v: serde_json::Value = serde_json::from_str(l).expect("each line is JSON");
                assert!(v.get("line").is_some(), "no line number: {l}");
            }
        }
        // Not UTF-8: a read error, reported.
        Err(e) => assert!(!e.to_string().is_empty()),
    }
    if let Ok(s) = std::str::from_utf8(input) {
        for line in s.lines() {
            let _ = parse_vector(line);
        }
    }
});
