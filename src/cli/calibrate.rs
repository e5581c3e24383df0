//! `leg_dh calibrate BAG --config CT.yaml -o PATIENT.yaml`: the patient's own hip center
//! (SCoRE over the pelvis and femur poses) and knee translation curves (fitted against
//! the configured curves as the prior) from a recorded sweep, written as a complete
//! parameter file that `replay --config` and the node load as it is.
//!
//! Two passes over the same samples: the hip center first, because the femoral frame,
//! and so the measured knee translations, depend on it; then the knee curves measured
//! with the fitted hip center.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{bail, Context};

use super::output::{self, Staged};
use crate::bag::{read_tracking, TimedPose, TrackingStreams};
use crate::calibrate::{knot_grid, HipCenter, HipEstimate, KneeCurves, KneeEstimate};
use crate::model::Joint;
use crate::params::LegConfig;
use crate::params::{self, NodeId, Settings};
use crate::replay::{self, Counts, Row};

/// The figure `--plots DIR` holds.
const FIGURE: &str = "knee_translations.svg";

/// The flexion range a sweep must cover for the curves to be worth applying.
pub const MIN_FLEXION_SPAN_DEG: f64 = 60.0;

/// The arguments of `leg_dh calibrate`, parsed by the binary as they are declared here.
#[derive(Debug, Clone, clap::Args)]
pub struct Options {
    /// A .mcap file or a rosbag2 directory with the tracking topics.
    pub bag: PathBuf,
    /// ROS 2 parameter file with the CT calibration.
    #[arg(long)]
    pub config: PathBuf,
    /// The calibrated parameter file to write.
    #[arg(long, short)]
    pub out: PathBuf,
    /// Use poses from this many seconds after the bag's first one.
    #[arg(long)]
    pub from: Option<f64>,
    /// ... up to this many seconds after it.
    #[arg(long)]
    pub to: Option<f64>,
    /// Write the figure of the measured translations and the curves into DIR.
    #[arg(long)]
    pub plots: Option<PathBuf>,
}

/// What was fitted, for the report and the tests.
pub struct Fit {
    /// The input's settings with the fitted hip center and knee curves in place.
    pub settings: Settings,
    /// The SCoRE hip center.
    pub hip: HipEstimate,
    /// The CT hip center the input had (pelvis body frame).
    pub hip_ct: nalgebra::Vector3<f64>,
    /// The knee curves, fitted with the SCoRE hip center.
    pub knee: KneeEstimate,
    /// Flexion covered by the samples (rad).
    pub coverage: (f64, f64),
    /// Samples the knee pass measured.
    pub samples: usize,
    /// What the knee pass skipped or refused (the hip pass sees the same poses), by reason.
    pub refused: Counts,
    /// (flexion, [sliding, medial, gap]) of every sample, for the figure.
    pub measured: Vec<(f64, [f64; 3])>,
}

fn window(streams: TrackingStreams, from: Option<f64>, to: Option<f64>) -> TrackingStreams {
    let start = [&streams.pelvis, &streams.femur, &streams.tibia]
        .iter()
        .filter_map(|s| s.first().map(|p| p.log_time_ns))
        .min()
        .unwrap_or(0);
    let keep = |v: Vec<TimedPose>| -> Vec<TimedPose> {
        v.into_iter()
            .filter(|p| {
                let t = p.log_time_ns.saturating_sub(start) as f64 * 1e-9;
                from.is_none_or(|f| t >= f) && to.is_none_or(|e| t < e)
            })
            .collect()
    };
    TrackingStreams {
        pelvis: keep(streams.pelvis),
        femur: keep(streams.femur),
        tibia: keep(streams.tibia),
    }
}

fn rows(config: &LegConfig, streams: &TrackingStreams) -> anyhow::Result<replay::Replay> {
    let measurer = config.measurer()?;
    Ok(replay::run(
        config,
        &measurer,
        [&streams.pelvis, &streams.femur, &streams.tibia],
        |_| {},
    ))
}

/// Fits the patient's hip center and knee curves from `streams`, over `base`.
pub fn fit(base: &Settings, streams: &TrackingStreams) -> anyhow::Result<Fit> {
    let replay::Replay {
        rows: first,
        counts,
    } = rows(&base.config, streams)?;
    if first.is_empty() {
        bail!(
            "no measurable sample in the bag ({})",
            refused_summary(&counts).join("; ")
        );
    }
    let mut hip = HipCenter::new();
    for r in &first {
        hip.update(&r.pelvis, &r.femur);
    }
    let hip = hip.estimate().context("hip center (SCoRE)")?;
    let mut settings = base.clone();
    settings.config.calibration.hip_center = hip.in_pelvis;
    let replay::Replay {
        rows: second,
        counts: refused,
    } = rows(&settings.config, streams)?;

    let flexion = |r: &Row| r.m.angles.get(Joint::KneeFlexion);
    let covered = second
        .iter()
        .map(flexion)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), f| {
            (lo.min(f), hi.max(f))
        });
    let prior_curves = base.config.knee_coupling()?;
    let prior_knots = &base.config.coupling.flexion_knots;
    let knots = knot_grid(
        covered.0.min(prior_knots.first().copied().unwrap_or(0.0)),
        covered.1.max(prior_knots.last().copied().unwrap_or(0.0)),
    );
    let prior: [Vec<f64>; 3] =
        std::array::from_fn(|c| knots.iter().map(|k| prior_curves.eval(*k)[c]).collect());
    let mut knee = KneeCurves::new(&knots, [&prior[0], &prior[1], &prior[2]])?;
    let mut measured = Vec::with_capacity(second.len());
    for r in &second {
        let a = &r.m.angles;
        let t = [
            a.get(Joint::KneeSliding),
            a.get(Joint::KneeMedial),
            a.get(Joint::KneeGap),
        ];
        knee.update(flexion(r), t);
        measured.push((flexion(r), t));
    }
    let knee = knee.estimate();
    let coverage = knee.require_coverage(MIN_FLEXION_SPAN_DEG.to_radians())?;
    let c = &mut settings.config.coupling;
    c.flexion_knots = knee.knots.clone();
    c.sliding_knots = knee.curves[0].clone();
    c.medial_knots = knee.curves[1].clone();
    c.gap_knots = knee.curves[2].clone();
    // Checked whole, as any parameter file: a fit the model cannot take is refused here.
    let settings = Settings::from_params(&settings.to_params())
        .map_err(|e| anyhow::anyhow!("the fitted parameters are not valid: {e}"))?;
    Ok(Fit {
        settings,
        hip_ct: base.config.calibration.hip_center,
        hip,
        knee,
        coverage,
        samples: second.len(),
        refused,
        measured,
    })
}

fn mm(x: f64) -> f64 {
    x * 1e3
}

/// What was skipped or refused, one entry per kind and reason, the reasons as the
/// measurement pipeline names them (a sample whose bodies are in different frames names
/// the three frames).
fn refused_summary(c: &Counts) -> Vec<String> {
    let per_body = |v: &[usize; 3]| format!("pelvis {}, femur {}, tibia {}", v[0], v[1], v[2]);
    let mut out = vec![
        format!("{} samples refused", c.invalid.values().sum::<usize>()),
        format!(
            "{} poses unpaired ({})",
            c.unpaired.iter().sum::<usize>(),
            per_body(&c.unpaired)
        ),
        format!(
            "{} poses out of order ({})",
            c.out_of_order.iter().sum::<usize>(),
            per_body(&c.out_of_order)
        ),
    ];
    out.extend(
        c.invalid
            .iter()
            .map(|(why, n)| format!("refused {n}: {why}")),
    );
    out
}

/// The comment heading the written file, and the table printed.
pub fn report(c: &Fit) -> String {
    let mut s = String::new();
    let shift = c.hip.in_pelvis - c.hip_ct;
    let _ = writeln!(
        s,
        "hip center (SCoRE): shift from CT ({:.2}, {:.2}, {:.2}) mm, |shift| {:.2} mm; RMS residual {:.3} mm; hip range of motion {:.1} deg; condition {:.2e}",
        mm(shift.x),
        mm(shift.y),
        mm(shift.z),
        mm(shift.norm()),
        mm(c.hip.rms_residual),
        c.hip.range_of_motion.to_degrees(),
        c.hip.condition
    );
    let k = &c.knee;
    let _ = writeln!(
        s,
        "knee curves: {} samples, flexion covered {:.1}..{:.1} deg; RMS residual sliding {:.3} mm, medial {:.3} mm, gap {:.3} mm",
        c.samples,
        c.coverage.0.to_degrees(),
        c.coverage.1.to_degrees(),
        mm(k.rms[0]),
        mm(k.rms[1]),
        mm(k.rms[2])
    );
    let mut skipped = refused_summary(&c.refused).into_iter();
    let _ = writeln!(
        s,
        "skipped: {}",
        skipped.by_ref().take(3).collect::<Vec<_>>().join("; ")
    );
    for line in skipped {
        let _ = writeln!(s, "  {line}");
    }
    let prior_only: Vec<String> = k
        .knots
        .iter()
        .zip(&k.prior_only)
        .filter(|(_, p)| **p)
        .map(|(x, _)| format!("{:.0}", x.to_degrees()))
        .collect();
    if !prior_only.is_empty() {
        let _ = writeln!(
            s,
            "prior-dominated knots (their own data outweighed by the prior and their neighbours, deg): {}",
            prior_only.join(", ")
        );
    }
    let _ = writeln!(
        s,
        "knot (deg)  samples   weight  sliding prior -> fit (mm)  medial prior -> fit (mm)  gap prior -> fit (mm)"
    );
    for i in 0..k.knots.len() {
        let _ = writeln!(
            s,
            "{:>10.1}  {:>7}  {:>7.2}  {:>8.3} -> {:>8.3}  {:>8.3} -> {:>8.3}  {:>7.3} -> {:>7.3}{}",
            k.knots[i].to_degrees(),
            k.per_knot_samples.get(i).copied().unwrap_or(0),
            k.data_weight.get(i).copied().unwrap_or(0.0),
            mm(k.prior[0][i]),
            mm(k.curves[0][i]),
            mm(k.prior[1][i]),
            mm(k.curves[1][i]),
            mm(k.prior[2][i]),
            mm(k.curves[2][i]),
            if k.prior_only.get(i).copied().unwrap_or(false) {
                "  (prior-dominated)"
            } else {
                ""
            }
        );
    }
    s
}

/// Calibrates from `o.bag` over `o.config` and writes the parameter file `o.out` (and
/// the figure into `o.plots`), all or nothing; the report goes to `stdout`.
pub fn run(o: &Options, mut stdout: impl std::io::Write) -> anyhow::Result<Fit> {
    // Both outputs are judged before the work and put in place together after it
    // (src/cli/output.rs): a failed run writes neither.
    let inputs = [
        ("the bag", o.bag.as_path()),
        ("--config", o.config.as_path()),
    ];
    output::refuse_inputs("--out", &o.out, &inputs)?;
    if let Some(d) = &o.plots {
        output::refuse_inputs("--plots", d, &inputs)?;
        output::refuse_inputs("--plots", &d.join(FIGURE), &inputs)?;
    }
    let mut staged = Staged::new();
    output::check_file(&o.out)?;
    let plots = o.plots.as_ref().map(|d| staged.dir(d)).transpose()?;
    let figure = plots.as_ref().map(|d| d.join(FIGURE));
    if let Some(f) = &figure {
        output::check_file(f)?;
    }
    let text = crate::params::read_params_file(&o.config)?;
    let node = NodeId::default();
    let (_, base) = params::load(&[text], &[], &node)
        .with_context(|| format!("config {}", o.config.display()))?;
    let streams = read_tracking(&o.bag, &base.config.tracking.bag_topics())
        .with_context(|| format!("reading {}", o.bag.display()))?;
    let streams = window(streams, o.from, o.to);
    let c = fit(&base, &streams)?;
    let report = report(&c);
    let header = format!(
        "leg_dh parameters calibrated by `leg_dh calibrate` from {} over {}.\n{report}",
        o.bag.display(),
        o.config.display()
    );
    let mut map = c.settings.to_params();
    // The node-only values of the input are kept as they were.
    for (k, v) in base.to_params() {
        if matches!(params::lookup(&k), Some(s) if s.layer == params::Layer::Node) {
            map.insert(k, v);
        }
    }
    let file = params::params_file(&map, &node.name, header.trim_end());
    staged.write(&o.out, file.as_bytes())?;
    if let Some(f) = &figure {
        let tmp = staged.file(f)?;
        crate::calibrate::plots::knee_translations(&tmp, &c.measured, &c.knee)
            .map_err(|e| anyhow::anyhow!("figure {}: {e}", f.display()))?;
    }
    staged.commit()?;
    stdout.write_all(report.as_bytes())?;
    writeln!(stdout, "wrote {}", o.out.display())?;
    if let Some(dir) = &o.plots {
        writeln!(stdout, "wrote {}", dir.join(FIGURE).display())?;
    }
    Ok(c)
}
