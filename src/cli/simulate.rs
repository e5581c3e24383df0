//! `leg_dh simulate`: a synthetic cadaver session as a ROS 2 bag plus its parameter file.

use std::io::Write;
use std::path::Path;
use std::time::Instant;

use crate::sim::{simulate, SimError, SimOptions};

/// Simulates the session and prints a one-line summary to `out`.
pub fn run(options: SimOptions, bag: &Path, mut out: impl Write) -> anyhow::Result<()> {
    let started = Instant::now();
    let (seed, duration, rate) = (options.seed, options.duration, options.rate);
    let report = simulate(options, bag).map_err(|e| match e {
        SimError::InvalidOption { name, reason } => anyhow::anyhow!("--{name}: {reason}"),
        other => other.into(),
    })?;
    writeln!(
        out,
        "simulated {} samples ({duration} s at {rate} Hz, seed {seed}) in {:.2} s: wrote {} and {}",
        report.samples,
        started.elapsed().as_secs_f64(),
        report.bag.display(),
        report.config.display()
    )?;
    Ok(())
}
