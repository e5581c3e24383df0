//! `leg_dh`: the command-line edge of the library. Errors become `anyhow` reports here.

use std::io::Write;
use std::path::PathBuf;

use anyhow::Context;
use clap::{Parser, Subcommand};

use leg_dh::config::LegConfig;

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
    /// Write the URDF of the configured leg (joint values anatomical, 0 = straight leg).
    Urdf {
        /// ROS 2 parameter file; default: the built-in patient.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Output file (default: stdout).
        #[arg(long, short)]
        out: Option<PathBuf>,
    },
}

fn load_config(path: Option<&PathBuf>) -> anyhow::Result<LegConfig> {
    match path {
        Some(p) => LegConfig::from_file(p).with_context(|| format!("config {}", p.display())),
        None => Ok(LegConfig::builtin()),
    }
}

fn main() -> anyhow::Result<()> {
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info")),
        )
        .init();
    let cli = Cli::parse();
    match cli.command {
        Command::Fk {
            config,
            dh,
            procedure,
        } => {
            let config = load_config(config.as_ref())?;
            let stdin = std::io::stdin().lock();
            let stdout = std::io::BufWriter::new(std::io::stdout().lock());
            leg_dh::cli::fk::run(&config, procedure.as_deref(), dh, stdin, stdout)?;
        }
        Command::Urdf { config, out } => {
            let config = load_config(config.as_ref())?;
            let text = leg_dh::urdf::to_string(&config)?;
            match out {
                Some(path) => std::fs::write(&path, text)
                    .with_context(|| format!("writing {}", path.display()))?,
                None => std::io::stdout().lock().write_all(text.as_bytes())?,
            }
        }
    }
    Ok(())
}
