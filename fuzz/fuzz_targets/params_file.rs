//! Params files at node start-up (`params::load`, `file_entries`) on arbitrary text:
//! up to four files (split at NUL bytes) for one of several node names. Invariants: an
//! accepted set of files gives settings the node's core takes and that read back from
//! their own map, and the map dumped as a
//! params file (`leg_dh params`) loads back to the same map.
#![no_main]

use leg_dh::node::core::Core;
use leg_dh::params::{self, file_entries, NodeId, Settings};
use libfuzzer_sys::fuzz_target;

fn node(sel: u8) -> NodeId {
    let (namespace, name) = match sel % 4 {
        0 => ("/", "leg_dh"),
        1 => ("/left", "leg_dh"),
        2 => ("/a/b", "knee"),
        _ => ("/", "other"),
    };
    NodeId {
        namespace: namespace.into(),
        name: name.into(),
    }
}

fuzz_target!(|data: &[u8]| {
    let Some((&sel, rest)) = data.split_first() else {
        return;
    };
    let Ok(text) = std::str::from_utf8(rest) else {
        return;
    };
    let id = node(sel);
    let files: Vec<String> = text.split('\0').take(4).map(str::to_owned).collect();
    for f in &files {
        let _ = file_entries(f, &id);
    }
    let Ok((map, settings)) = params::load(&files, &[], &id) else {
        return;
    };
    // Settings normalise (the model frame's quaternion), so their map may differ from the
    // file's in the last bits; read back, it must give the same settings.
    let again = Settings::from_params(&settings.to_params()).expect("settings' own map");
    assert_eq!(again, settings, "settings do not read back from their map");
    Core::new(settings, &id.name).expect("accepted parameters: node core");
    let dumped = params::params_file(&map, &id.name, "fuzz");
    let (again, _) = params::load(
        &[dumped.clone()],
        &[],
        &NodeId {
            namespace: "/".into(),
            name: id.name.clone(),
        },
    )
    .unwrap_or_else(|e| panic!("own dump does not load: {e}\n{dumped}"));
    assert_eq!(again, map, "dump and load differ");
});
