//! `leg_dh simulate`: a synthetic cadaver session as a ROS 2 bag plus its parameter file.

use std::io::Write;
use std::path::Path;
use std::time::Instant;

use nalgebra::Vector3;

use super::output::{self, Staged};
use crate::sim::{config_path, simulate, Preset, SimError, SimOptions};

/// `--patient`: which true patient the session tracks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum PatientArg {
    /// The patient the defaults describe (the default sliding curve, no medial/gap offsets, a CT
    /// hip center 0.2–0.3 mm off).
    Default,
    /// Femur 478 mm, tibia 391 mm, sliding up to 27 mm by 105° of flexion, medial up to
    /// 1.5 mm, gap 1–2 mm, CT hip center (3, −4, 2) mm off.
    Unseen,
}

impl From<PatientArg> for Preset {
    fn from(p: PatientArg) -> Self {
        match p {
            PatientArg::Default => Preset::Default,
            PatientArg::Unseen => Preset::Unseen,
        }
    }
}

/// `X,Y,Z` in millimetres (commas or spaces) to a vector in metres.
pub fn parse_mm3(s: &str) -> Result<Vector3<f64>, String> {
    let parts: Vec<&str> = s
        .split(|c: char| c == ',' || c.is_whitespace())
        .filter(|p| !p.is_empty())
        .collect();
    let v = parts
        .iter()
        .map(|p| p.parse::<f64>().map_err(|e| format!("{p:?}: {e}")))
        .collect::<Result<Vec<f64>, String>>()?;
    match v[..] {
        [x, y, z] if v.iter().all(|c| c.is_finite()) => Ok(Vector3::new(x, y, z) * 1e-3),
        [_, _, _] => Err(format!("{s:?}: the three millimetre values must be finite")),
        _ => Err(format!(
            "{s:?}: expected three millimetre values X,Y,Z, got {}",
            v.len()
        )),
    }
}

/// Simulates the session and prints a one-line summary to `out`.
pub fn run(options: SimOptions, bag: &Path, mut out: impl Write) -> anyhow::Result<()> {
    let started = Instant::now();
    let (seed, duration, rate) = (options.seed, options.duration, options.rate);
    let patient = Preset::ALL
        .into_iter()
        .find(|p| p.options().patient == options.patient)
        .map_or("custom", |p| p.name());
    // The bag and its parameter file are written into a scratch directory beside the
    // bag, under their own names (the file names the bag), and renamed into place only
    // when both are complete (src/cli/output.rs): a failed run leaves neither.
    let config = config_path(bag);
    if config == bag {
        anyhow::bail!(
            "--out: {} would be overwritten by its own parameter file; name the bag .mcap",
            bag.display()
        );
    }
    // Through a symlink the two outputs could be one file, the bag then replaced by
    // its parameter file.
    output::refuse_inputs("--out", &config, &[("--out", bag)]).map_err(|_| {
        anyhow::anyhow!(
            "--out: {} and its parameter file {} are one file (through a symlink); \
             nothing was written",
            bag.display(),
            config.display()
        )
    })?;
    let name = bag
        .file_name()
        .ok_or_else(|| anyhow::anyhow!("--out: {} names no file", bag.display()))?;
    let mut staged = Staged::new();
    output::check_file(bag)?;
    output::check_file(&config)?;
    let scratch = staged.scratch_dir(bag)?;
    let report = simulate(options, &scratch.join(name)).map_err(|e| match e {
        SimError::InvalidOption { name, reason } => anyhow::anyhow!("--{}: {reason}", flag(name)),
        other => other.into(),
    })?;
    staged.adopt(&report.bag, bag)?;
    staged.adopt(&report.config, &config)?;
    staged.commit()?;
    writeln!(
        out,
        "simulated {} samples ({duration} s at {rate} Hz, seed {seed}) of the {patient} patient in {:.2} s: wrote {} and {}",
        report.samples,
        started.elapsed().as_secs_f64(),
        bag.display(),
        config.display()
    )?;
    Ok(())
}

/// The command-line flag of a [`SimError::InvalidOption`] name.
fn flag(name: &str) -> String {
    match name {
        "hip_center_error" => "hip-center-error-mm".into(),
        // Curves and drifts come only from --patient.
        "sliding" | "medial" | "gap" | "medial_drift" | "gap_drift" => "patient".into(),
        other => other.replace('_', "-"),
    }
}
