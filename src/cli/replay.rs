//! `leg_dh replay BAG --config FILE --out DIR`: the paper's offline validation over a bag.

use std::collections::HashMap;
use std::io::IsTerminal;
use std::path::Path;

use anyhow::Context;
use serde_json::json;

use super::output::{self, Staged};
use crate::bag::{read_topic, read_tracking, topics, JointState};
use crate::params::LegConfig;
use crate::replay::{self, plots, summary::Stats, Replay};

/// Ground-truth topic the simulator writes; used when present.
pub const TRUTH_TOPIC: &str = "/ground_truth/joint_states";

type Plot = fn(&[replay::Row], &Path) -> Result<(), Box<dyn std::error::Error>>;

/// The figures and the functions drawing them.
const FIGURES: [(&str, Plot); 3] = [
    ("figure11_hip_angles.svg", plots::hip_angles),
    ("figure12_knee_angles.svg", plots::knee_angles),
    ("figure7_workspace.svg", plots::workspace),
];

/// What `run` wrote, for the caller's one-line report.
pub struct Outcome {
    /// Samples measured (the rows of `errors.csv`).
    pub samples: usize,
    /// The document written as `summary.json`.
    pub summary: serde_json::Value,
}

/// Refuses an `--out` directory that is, or holds where an output goes, one of the
/// inputs (the bag, and the parameter file when one is given): nothing read is written
/// over.
pub fn refuse_inputs(
    bag: &Path,
    config: Option<&Path>,
    out: &Path,
    plots_on: bool,
) -> Result<(), output::OutputError> {
    let inputs: Vec<(&str, &Path)> = std::iter::once(("the bag", bag))
        .chain(config.map(|c| ("--config", c)))
        .collect();
    output::refuse_inputs("--out", out, &inputs)?;
    for name in names(plots_on) {
        output::refuse_inputs("--out", &out.join(name), &inputs)?;
    }
    Ok(())
}

/// The files written into the output directory.
fn names(plots_on: bool) -> impl Iterator<Item = &'static str> {
    ["errors.csv", "summary.json"].into_iter().chain(
        plots_on
            .then_some(FIGURES.map(|(n, _)| n))
            .into_iter()
            .flatten(),
    )
}

/// Replays the tracking topics of `bag` through the measurement of `config` and writes
/// `errors.csv`, `summary.json` and (with `plots_on`) the figures into the directory
/// `out`, all or nothing (src/cli/output.rs).
pub fn run(bag: &Path, config: &LegConfig, out: &Path, plots_on: bool) -> anyhow::Result<Outcome> {
    refuse_inputs(bag, None, out, plots_on)?;
    let measurer = config.measurer()?;
    // Everything is staged and put in place only once the whole run has succeeded
    // (src/cli/output.rs): a failure leaves no truncated CSV or half a set of figures.
    // The targets are judged before the bag is read, so a refused one costs nothing.
    let mut staged = Staged::new();
    let dir = staged.dir(out)?;
    for name in names(plots_on) {
        output::check_file(&dir.join(name))?;
    }
    let streams = read_tracking(bag, &config.tracking.bag_topics())
        .with_context(|| format!("reading {}", bag.display()))?;
    let total = streams.pelvis.len() + streams.femur.len() + streams.tibia.len();
    let bar = std::io::stderr().is_terminal().then(|| {
        let b = indicatif::ProgressBar::new(total as u64);
        b.set_style(
            indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} poses {elapsed}")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        b
    });
    let Replay { rows, counts } = replay::run(
        config,
        &measurer,
        [&streams.pelvis, &streams.femur, &streams.tibia],
        |n| {
            if let Some(b) = &bar {
                b.set_position(n as u64);
            }
        },
    );
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    let csv_path = dir.join("errors.csv");
    let csv_tmp = staged.file(&csv_path)?;
    let file = std::fs::File::create(&csv_tmp)
        .with_context(|| format!("creating {}", csv_tmp.display()))?;
    replay::csv::write(&rows, std::io::BufWriter::with_capacity(1 << 20, file))
        .with_context(|| format!("writing {}", out.join("errors.csv").display()))?;

    let mut extra = Vec::new();
    if let Some(truth) = ground_truth(bag)? {
        // The paper's claim: with the true sliding put back, the model foot is within
        // e_max. Samples match the truth by header stamp.
        let mut residual_sliding = Vec::with_capacity(rows.len());
        let mut residual_all = Vec::with_capacity(rows.len());
        for r in &rows {
            if let Some(t) = truth.get(&r.stamp_ns) {
                residual_sliding
                    .push(measurer.foot_error_with_translations(&r.m, [t[0], 0.0, 0.0]));
                residual_all.push(measurer.foot_error_with_translations(&r.m, *t));
            }
        }
        let e_max = measurer.bound().e_max;
        extra.push((
            "ground_truth",
            json!({
                "topic": TRUTH_TOPIC,
                "matched_samples": residual_sliding.len(),
                "foot_error_with_true_sliding": Stats::of(residual_sliding.iter().copied()),
                "foot_error_with_true_translations": Stats::of(residual_all.iter().copied()),
                "with_true_sliding_within_e_max": residual_sliding.iter().filter(|v| **v <= e_max).count(),
            }),
        ));
    }
    let doc = replay::summary::build(
        &bag.display().to_string(),
        &rows,
        &counts,
        &measurer.bound(),
        extra,
    );
    staged.write(
        &dir.join("summary.json"),
        (serde_json::to_string_pretty(&doc)? + "\n").as_bytes(),
    )?;

    if plots_on {
        for (name, f) in FIGURES {
            let tmp = staged.file(&dir.join(name))?;
            f(&rows, &tmp).map_err(|e| anyhow::anyhow!("plotting {name}: {e}"))?;
        }
    }
    staged.commit()?;
    Ok(Outcome {
        samples: rows.len(),
        summary: doc,
    })
}

/// True (sliding, medial, gap) by header stamp, if the bag carries the simulator's truth.
fn ground_truth(bag: &Path) -> anyhow::Result<Option<HashMap<i64, [f64; 3]>>> {
    if !topics(bag)?.iter().any(|t| t.topic == TRUTH_TOPIC) {
        return Ok(None);
    }
    let msgs = read_topic::<JointState>(bag, TRUTH_TOPIC)?;
    let mut map = HashMap::with_capacity(msgs.len());
    for m in msgs {
        let js = &m.message;
        let get = |name: &str| {
            js.name
                .iter()
                .position(|n| n == name)
                .and_then(|i| js.position.get(i).copied())
        };
        if let (Some(s), Some(md), Some(g)) =
            (get("knee_sliding"), get("knee_medial"), get("knee_gap"))
        {
            map.insert(js.header.stamp_ns(), [s, md, g]);
        }
    }
    Ok(Some(map))
}
