//! `leg_dh`: the command-line edge of the library. Errors become `anyhow` reports here.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::{Parser, Subcommand};

use leg_dh::params::LegConfig;

#[derive(Debug, Parser)]
#[command(
    name = "leg_dh",
    version,
    about = "9-DOF DH model of the human leg (Strydom et al. 2020)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Forward kinematics: one joint vector per stdin line (10 numbers, canonical order),
    /// one JSON object per stdout line (metres, model frame W).
    Fk {
        /// ROS 2 parameter file (leg_dh: ros__parameters: ...); default: the built-in patient.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Read raw DH variables q1..q10 instead of anatomical values.
        #[arg(long)]
        dh: bool,
        /// Procedure whose locked joints are enforced (default: the configured one).
        #[arg(long)]
        procedure: Option<String>,
    },
    /// The configured knee coupling curves at given knee flexions (rad): CSV
    /// knee_flexion,knee_sliding,knee_medial,knee_gap (metres), one row per value.
    Coupling {
        /// ROS 2 parameter file; default: the built-in patient.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Comma-separated flexions; default: one per stdin line.
        #[arg(long, value_name = "A,B,...", allow_hyphen_values = true)]
        flexion: Option<String>,
    },
    /// Replay a bag's tracking topics through the measurement: errors.csv, summary.json
    /// and the paper's figures 7, 11 and 12 (SVG) in DIR.
    Replay {
        /// A .mcap file or a rosbag2 directory.
        bag: PathBuf,
        /// ROS 2 parameter file with the calibration (simulate writes one next to its bag).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Output directory (created if missing).
        #[arg(long)]
        out: PathBuf,
        /// Skip the SVG figures.
        #[arg(long)]
        no_plots: bool,
    },
    /// Calibrate a patient from a recorded sweep: the hip center by SCoRE and the knee
    /// translations as curves of flexion (the configured curves as the prior), written as
    /// a complete parameter file the node and `replay` load as it is.
    Calibrate(leg_dh::cli::calibrate::Options),
    /// Write the URDF of the configured leg (joint values anatomical, 0 = straight leg).
    Urdf {
        /// ROS 2 parameter file; default: the built-in patient.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Output file (default: stdout).
        #[arg(long, short)]
        out: Option<PathBuf>,
    },
    /// The ROS 2 node: desired angles -> /leg/foot_target, tracking -> /leg/model_error,
    /// the URDF on /robot_description. Arguments as for any ROS 2 node:
    /// --ros-args --params-file FILE [-p name:=value] [-r from:=to]. The domain id is
    /// ROS_DOMAIN_ID. Run it inside a loopback-only namespace (launch_scripts/node.sh).
    Node {
        /// --ros-args ... (everything after `node`).
        #[arg(trailing_var_arg = true, allow_hyphen_values = true, num_args = 0..)]
        ros_args: Vec<String>,
    },
    /// Every parameter with its value, as a complete ROS 2 parameter file (the defaults,
    /// or a file's values over them), each with its description, unit and range.
    Params {
        /// ROS 2 parameter file to read over the defaults.
        #[arg(long)]
        config: Option<PathBuf>,
        /// The parameter table in Markdown instead (the README's).
        #[arg(long)]
        markdown: bool,
    },
    /// Simulate a cadaver session: a ROS 2 MCAP bag of tracked rigid bodies and ground
    /// truth, and its parameter file beside it (session.mcap -> session.yaml).
    Simulate {
        /// Output bag (.mcap).
        #[arg(long, short)]
        out: PathBuf,
        /// Seed of the patient set-up, CT error and marker noise.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Session length in seconds (214.8 s at 120 Hz = 25,776 samples).
        #[arg(long, default_value_t = leg_dh::sim::DEFAULT_DURATION, allow_negative_numbers = true)]
        duration: f64,
        /// Tracking rate in Hz (at most 1 MHz, so stamps strictly increase).
        #[arg(long, default_value_t = leg_dh::sim::DEFAULT_RATE, allow_negative_numbers = true)]
        rate: f64,
        /// The true patient: its lengths, knee translation curves and CT hip-center error.
        #[arg(long, value_enum, default_value_t = leg_dh::cli::simulate::PatientArg::Default)]
        patient: leg_dh::cli::simulate::PatientArg,
        /// True femur length L4 in metres, instead of the patient's.
        #[arg(long, allow_negative_numbers = true)]
        femur_length: Option<f64>,
        /// True tibia length L10 in metres, instead of the patient's.
        #[arg(long, allow_negative_numbers = true)]
        tibia_length: Option<f64>,
        /// CT hip-center error X,Y,Z in mm in the model frame (lateral, anterior,
        /// superior), written into session.yaml instead of the patient's.
        #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true, value_parser = leg_dh::cli::simulate::parse_mm3)]
        hip_center_error_mm: Option<nalgebra::Vector3<f64>>,
    },
}

fn load_config(path: Option<&PathBuf>) -> anyhow::Result<LegConfig> {
    match path {
        Some(p) => LegConfig::from_file(p).with_context(|| format!("config {}", p.display())),
        None => Ok(LegConfig::builtin()),
    }
}

/// Stdout, its broken pipe told apart from every other write error: a reader that has
/// seen enough (`leg_dh fk ... | head -1`) ends the run quietly, as it does for the
/// standard Unix tools, rather than as a failure.
struct Stdout(std::io::StdoutLock<'static>);

#[derive(Debug)]
struct StdoutClosed;

impl std::fmt::Display for StdoutClosed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("stdout was closed by its reader")
    }
}

impl std::error::Error for StdoutClosed {}

impl Stdout {
    fn new() -> Self {
        Self(std::io::stdout().lock())
    }

    fn mark(e: std::io::Error) -> std::io::Error {
        if e.kind() == std::io::ErrorKind::BrokenPipe {
            std::io::Error::new(std::io::ErrorKind::BrokenPipe, StdoutClosed)
        } else {
            e
        }
    }
}

impl Write for Stdout {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.write(buf).map_err(Self::mark)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.0.flush().map_err(Self::mark)
    }
}

fn stdout_closed(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<std::io::Error>()
            .and_then(|io| io.get_ref())
            .is_some_and(|inner| inner.is::<StdoutClosed>())
    })
}

fn main() -> std::process::ExitCode {
    // Colour only on a terminal: logs redirected to files (tests, launch scripts, systemd)
    // stay plain text.
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info")),
        )
        .init();
    match run(Cli::parse()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        // Everything was written that the reader wanted; the files are complete.
        Err(e) if stdout_closed(&e) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            // A closed stderr cannot be reported anywhere, and must not panic.
            // One line: the error and its causes joined by ": ", so a log or a test
            // harness sees what is wrong without a multi-line report.
            let _ = writeln!(std::io::stderr(), "Error: {}", one_line(&e));
            std::process::ExitCode::FAILURE
        }
    }
}

/// The error and its causes on one line, `a: b: c`, leaving out a cause that its parent's
/// message already states (the library's errors carry their source in their text, so
/// `{:#}` would print it twice).
fn one_line(e: &anyhow::Error) -> String {
    let mut out = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if out.contains(&text) {
            continue;
        }
        if !out.is_empty() {
            out.push_str(": ");
        }
        out.push_str(&text);
    }
    out
}

fn config_input(c: &Option<PathBuf>) -> Vec<(&'static str, &Path)> {
    c.iter().map(|c| ("--config", c.as_path())).collect()
}

/// The files a command reads, each with the argument that names it.
fn inputs(command: &Command) -> Vec<(&'static str, &Path)> {
    match command {
        Command::Fk { config: c, .. }
        | Command::Coupling { config: c, .. }
        | Command::Urdf { config: c, .. }
        | Command::Params { config: c, .. } => config_input(c),
        Command::Replay { bag, config: c, .. } => {
            let mut v = vec![("the bag", bag.as_path())];
            v.extend(config_input(c));
            v
        }
        Command::Calibrate(o) => {
            vec![
                ("the bag", o.bag.as_path()),
                ("--config", o.config.as_path()),
            ]
        }
        Command::Node { .. } | Command::Simulate { .. } => vec![],
    }
}

fn run(cli: Cli) -> anyhow::Result<()> {
    // Before anything is read or written: stdout redirected into an input.
    leg_dh::cli::output::refuse_stdout_onto(&inputs(&cli.command))?;
    match cli.command {
        Command::Fk {
            config,
            dh,
            procedure,
        } => {
            let config = load_config(config.as_ref())?;
            let stdin = std::io::stdin().lock();
            let stdout = std::io::BufWriter::new(Stdout::new());
            leg_dh::cli::fk::run(&config, procedure.as_deref(), dh, stdin, stdout)?;
        }
        Command::Coupling { config, flexion } => {
            let config = load_config(config.as_ref())?;
            let stdin = std::io::stdin().lock();
            let stdout = std::io::BufWriter::new(Stdout::new());
            let counts = leg_dh::cli::coupling::run(
                &config,
                flexion.as_deref(),
                stdin,
                stdout,
                std::io::stderr().lock(),
            )?;
            if counts.rejected > 0 {
                anyhow::bail!(
                    "{} of {} flexion values rejected (each named above)",
                    counts.rejected,
                    counts.rejected + counts.evaluated
                );
            }
        }
        Command::Replay {
            bag,
            config,
            out,
            no_plots,
        } => {
            leg_dh::cli::replay::refuse_inputs(&bag, config.as_deref(), &out, !no_plots)?;
            let config = load_config(config.as_ref())?;
            let outcome = leg_dh::cli::replay::run(&bag, &config, &out, !no_plots)?;
            let s = &outcome.summary;
            let mm = |v: &serde_json::Value| v.as_f64().map_or(f64::NAN, |x| x * 1e3);
            writeln!(
                Stdout::new(),
                "{} samples -> {}: knee error median {:.3} mm, foot error (paper) max {:.2} mm, foot error (coupled) max {:.3} mm, e_max {:.2} mm, skipped poses {}",
                outcome.samples,
                out.display(),
                mm(&s["errors"]["knee_error_norm"]["median"]),
                mm(&s["errors"]["foot_error_norm"]["max"]),
                mm(&s["errors"]["foot_error_coupled_norm"]["max"]),
                mm(&s["uncertainty"]["e_max"]),
                s["skipped"]["total_poses"]
            )?;
        }
        Command::Calibrate(options) => {
            leg_dh::cli::calibrate::run(&options, Stdout::new())?;
        }
        Command::Urdf { config, out } => {
            if let (Some(path), Some(c)) = (&out, &config) {
                leg_dh::cli::output::refuse_inputs("--out", path, &[("--config", c)])?;
            }
            let config = load_config(config.as_ref())?;
            let text = leg_dh::urdf::LinkTree::new(&config.leg()?, &config.limits).urdf()?;
            match out {
                Some(path) => {
                    let mut staged = leg_dh::cli::output::Staged::new();
                    staged.write(&path, text.as_bytes())?;
                    staged.commit()?;
                }
                None => Stdout::new().write_all(text.as_bytes())?,
            }
        }
        Command::Params { config, markdown } => {
            let text = match config {
                Some(p) => leg_dh::params::read_params_file(&p)?,
                None => String::new(),
            };
            let files: Vec<String> = if text.is_empty() { vec![] } else { vec![text] };
            let node = leg_dh::params::NodeId::default();
            let (map, _) = leg_dh::params::load(&files, &[], &node)?;
            let out = if markdown {
                leg_dh::params::markdown_table(&map)
            } else {
                leg_dh::params::params_file(&map, &node.name, leg_dh::params::DEFAULTS_HEADER)
            };
            Stdout::new().write_all(out.as_bytes())?;
        }
        Command::Node { ros_args } => leg_dh::cli::node::run(&ros_args)?,
        Command::Simulate {
            out,
            seed,
            duration,
            rate,
            patient,
            femur_length,
            tibia_length,
            hip_center_error_mm,
        } => {
            let mut options = leg_dh::sim::SimOptions {
                seed,
                duration,
                rate,
                ..leg_dh::sim::Preset::from(patient).options()
            };
            options.femur_length = femur_length.unwrap_or(options.femur_length);
            options.tibia_length = tibia_length.unwrap_or(options.tibia_length);
            if let Some(e) = hip_center_error_mm {
                options.patient.hip_center_error = Some(e);
            }
            leg_dh::cli::simulate::run(options, &out, Stdout::new())?;
        }
    }
    Ok(())
}
