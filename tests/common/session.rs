//! A short simulated session for tests that need a real bag and its parameter file.

use std::path::{Path, PathBuf};

use leg_dh::sim::{simulate, SimOptions};

/// A 1 s simulated session in `dir`: the bag and the parameter file written beside it.
pub fn simulated(dir: &Path) -> (PathBuf, PathBuf) {
    let bag = dir.join("s.mcap");
    simulate(
        SimOptions {
            duration: 1.0,
            ..SimOptions::default()
        },
        &bag,
    )
    .expect("a 1 s simulated session is written");
    (bag, dir.join("s.yaml"))
}
