//! `leg_dh fk`: joint vectors on stdin, one JSON object per line on stdout.

use std::io::{BufRead, Write};

use serde::Serialize;

use super::lines::for_each_line;
pub use super::lines::MAX_LINE_BYTES;
use crate::model::limits::validate;
use crate::model::{Anatomical, DhVariables, Leg, Procedure, JOINT_COUNT};
use crate::params::LegConfig;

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
/// An empty field between commas (`1,,2`) is an error rather than skipped, so a missing
/// value never shifts the later ones onto the wrong joints.
pub fn parse_vector(text: &str) -> Result<[f64; JOINT_COUNT], String> {
    let cleaned = text.trim().trim_start_matches('[').trim_end_matches(']');
    let mut fields: Vec<&str> = Vec::with_capacity(JOINT_COUNT);
    let parts: Vec<&str> = cleaned.split(',').collect();
    for part in &parts {
        let before = fields.len();
        fields.extend(part.split_whitespace());
        if fields.len() == before && parts.len() > 1 {
            return Err(format!(
                "field {} is empty (nothing between commas): every joint needs a value",
                before + 1
            ));
        }
    }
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
        leg.to_anatomical(&DhVariables(values))
    } else {
        Anatomical(values)
    };
    validate(&anat, &config.limits, procedure).map_err(|e| e.to_string())?;
    let q = if dh {
        DhVariables(values)
    } else {
        leg.to_dh(&anat)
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

/// Runs FK over every non-empty, non-`#` line of `input`. A rejected line (malformed,
/// not UTF-8, longer than [`MAX_LINE_BYTES`], outside a limit) yields an error object
/// with its line number and the run goes on. Returns the number of rejected lines.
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
    for_each_line(
        input,
        " (a joint vector is ten numbers)",
        |n, text| -> anyhow::Result<()> {
            let result = text.and_then(|text| evaluate(&leg, config, procedure, dh, n, text));
            let json = match result {
                Ok(ok) => serde_json::to_string(&ok)?,
                Err(error) => {
                    rejected += 1;
                    tracing::warn!(line = n, %error, "rejected joint vector");
                    serde_json::to_string(&ErrorLine { line: n, error })?
                }
            };
            writeln!(output, "{json}")?;
            Ok(())
        },
    )?;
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
    fn empty_fields_are_errors_not_skipped() {
        // Before, "1,,0,..." dropped the empty field and put 0 on hip_flexion's neighbour.
        let input = "0,,0,0,0,0,0,0,0,0,0\n0,0,0,0,0,0,0,0,0,0,\n[0, 0, 0, 0, 0, 0, 0, 0, 0, 0]\n";
        let out = run_str(input, false, None);
        assert_eq!(out.len(), 3);
        assert_eq!(out[0]["line"], 1);
        assert!(out[0]["error"]
            .as_str()
            .unwrap()
            .starts_with("field 2 is empty"));
        assert_eq!(out[1]["line"], 2);
        assert!(out[1]["error"]
            .as_str()
            .unwrap()
            .starts_with("field 11 is empty"));
        assert!(out[2].get("foot_position").is_some());
    }

    #[test]
    fn bad_utf8_and_long_lines_are_reported_by_line_and_the_run_goes_on() {
        let mut input = b"0 0 0 0 0 0 0 0 0 0\n0 0 \xff 0\n".to_vec();
        input.extend(std::iter::repeat_n(b'0', MAX_LINE_BYTES + 1));
        input.extend(b"\n# \xfe comment\n");
        input.extend(std::iter::repeat_n(b' ', MAX_LINE_BYTES));
        input.extend(b"\n0,0,0,0,0,0,0,0,0,0");
        let mut out = Vec::new();
        let rejected = run(&LegConfig::builtin(), None, false, &input[..], &mut out).unwrap();
        let out: Vec<serde_json::Value> = String::from_utf8(out)
            .unwrap()
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect();
        assert_eq!(rejected, 2);
        assert_eq!(out.len(), 4);
        assert!(out[0].get("foot_position").is_some());
        assert_eq!(out[1]["line"], 2);
        assert_eq!(out[1]["error"], "not UTF-8 text (invalid byte at column 5)");
        assert_eq!(out[2]["line"], 3);
        assert!(out[2]["error"]
            .as_str()
            .unwrap()
            .starts_with("longer than 65536 bytes"));
        // A line of exactly the limit is read (blank here), the last line needs no newline.
        assert_eq!(out[3]["line"], 6);
        assert!(out[3].get("foot_position").is_some());
    }

    #[test]
    fn dh_mode_takes_raw_variables() {
        let h = std::f64::consts::FRAC_PI_2;
        let out = run_str(&format!("0 {h} {h} {h} {h} 0 0 0 0 {}\n", -h), true, None);
        assert!((out[0]["knee"][2].as_f64().unwrap() + 0.453).abs() < 1e-15);
    }
}
