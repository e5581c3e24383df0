//! `leg_dh fk`: joint vectors on stdin, one JSON object per line on stdout.

use std::io::{BufRead, Write};

use serde::Serialize;

use crate::config::LegConfig;
use crate::model::limits::validate;
use crate::model::{Anatomical, DhVariables, Leg, Procedure, JOINT_COUNT};

#[derive(Debug, Serialize)]
struct FkLine {
    line: usize,
    knee: [f64; 3],
    tibia_top: [f64; 3],
    foot_position: [f64; 3],
    /// Row-major 3×3 rotation of DH frame 10 in W.
    foot_rotation: [[f64; 3]; 3],
}

#[derive(Debug, Serialize)]
struct ErrorLine {
    line: usize,
    error: String,
}

/// Parses 10 numbers separated by whitespace and/or commas (a JSON array also works).
pub fn parse_vector(text: &str) -> Result<[f64; JOINT_COUNT], String> {
    let cleaned = text.trim().trim_start_matches('[').trim_end_matches(']');
    let fields: Vec<&str> = cleaned
        .split(|c: char| c == ',' || c.is_whitespace())
        .filter(|s| !s.is_empty())
        .collect();
    if fields.len() != JOINT_COUNT {
        return Err(format!(
            "expected {JOINT_COUNT} numbers in canonical joint order, got {}",
            fields.len()
        ));
    }
    let mut out = [0.0; JOINT_COUNT];
    for (i, f) in fields.iter().enumerate() {
        out[i] = f
            .parse::<f64>()
            .map_err(|_| format!("{}: '{f}' is not a number", crate::model::JOINT_NAMES[i]))?;
    }
    Ok(out)
}

fn evaluate(
    leg: &Leg,
    config: &LegConfig,
    procedure: &Procedure,
    dh: bool,
    line: usize,
    text: &str,
) -> Result<FkLine, String> {
    let values = parse_vector(text)?;
    let anat = if dh {
        DhVariables(values).to_anatomical()
    } else {
        Anatomical(values)
    };
    validate(&anat, &config.limits, procedure).map_err(|e| e.to_string())?;
    let q = if dh {
        DhVariables(values)
    } else {
        anat.to_dh()
    };
    let f = leg.frames(&q);
    let v = |p: nalgebra::Vector3<f64>| [p.x, p.y, p.z];
    let r = f.foot().rotation.matrix();
    Ok(FkLine {
        line,
        knee: v(f.knee()),
        tibia_top: v(f.tibia_top()),
        foot_position: v(f.foot().translation.vector),
        foot_rotation: [
            [r[(0, 0)], r[(0, 1)], r[(0, 2)]],
            [r[(1, 0)], r[(1, 1)], r[(1, 2)]],
            [r[(2, 0)], r[(2, 1)], r[(2, 2)]],
        ],
    })
}

/// Runs FK over every non-empty, non-`#` line of `input`. A rejected line yields an
/// error object and the run goes on. Returns the number of rejected lines.
pub fn run(
    config: &LegConfig,
    procedure: Option<&str>,
    dh: bool,
    input: impl BufRead,
    mut output: impl Write,
) -> anyhow::Result<usize> {
    let leg = config.leg()?;
    let procedure = config.procedure(procedure)?;
    let mut rejected = 0;
    for (n, line) in input.lines().enumerate() {
        let line = line?;
        let text = line.trim();
        if text.is_empty() || text.starts_with('#') {
            continue;
        }
        let json = match evaluate(&leg, config, procedure, dh, n + 1, text) {
            Ok(ok) => serde_json::to_string(&ok)?,
            Err(error) => {
                rejected += 1;
                tracing::warn!(line = n + 1, %error, "rejected joint vector");
                serde_json::to_string(&ErrorLine { line: n + 1, error })?
            }
        };
        writeln!(output, "{json}")?;
    }
    output.flush()?;
    Ok(rejected)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run_str(input: &str, dh: bool, procedure: Option<&str>) -> Vec<serde_json::Value> {
        let mut out = Vec::new();
        run(
            &LegConfig::builtin(),
            procedure,
            dh,
            input.as_bytes(),
            &mut out,
        )
        .unwrap();
        String::from_utf8(out)
            .unwrap()
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect()
    }

    #[test]
    fn straight_leg_line_gives_hand_values() {
        let out = run_str("0 0 0 0 0 0 0 0 0 0\n", false, None);
        assert_eq!(out.len(), 1);
        let foot = out[0]["foot_position"].as_array().unwrap();
        assert!((foot[2].as_f64().unwrap() + 0.825).abs() < 1e-15);
        assert_eq!(out[0]["foot_rotation"][1][1].as_f64().unwrap(), -1.0);
    }

    #[test]
    fn bad_lines_become_error_objects_without_stopping() {
        let input = "1 2 3\n0 0 0 0 0 0 0 0 0 x\n0 9 0 0 0 0 0 0 0 0\n0 NaN 0 0 0 0 0 0 0 0\n\n0,0,0,0,0,0,0,0,0,0\n";
        let out = run_str(input, false, None);
        assert_eq!(out.len(), 5);
        assert!(out[0]["error"]
            .as_str()
            .unwrap()
            .contains("expected 10 numbers"));
        assert!(out[1]["error"]
            .as_str()
            .unwrap()
            .starts_with("knee_rotation:"));
        assert!(out[2]["error"]
            .as_str()
            .unwrap()
            .starts_with("hip_flexion:"));
        assert!(out[3]["error"]
            .as_str()
            .unwrap()
            .contains("not a finite number"));
        assert_eq!(out[4]["line"], 6);
        assert!(out[4].get("foot_position").is_some());
    }

    #[test]
    fn locked_joint_is_rejected_under_a_procedure() {
        let out = run_str("0 0 0 0.1 0 0 0 0 0 0\n", false, Some("knee_arthroscopy"));
        assert!(out[0]["error"]
            .as_str()
            .unwrap()
            .starts_with("hip_rotation:"));
    }

    #[test]
    fn dh_mode_takes_raw_variables() {
        let h = std::f64::consts::FRAC_PI_2;
        let out = run_str(&format!("0 {h} {h} {h} {h} 0 0 0 0 {}\n", -h), true, None);
        assert!((out[0]["knee"][2].as_f64().unwrap() + 0.453).abs() < 1e-15);
    }
}
