//! `leg_dh coupling`: the configured knee coupling curves (docs/model.md §9) at given
//! knee flexions, as CSV on stdout. What the model puts on the knee translations,
//! open to a check against another implementation of the same curve.

use std::io::{BufRead, Write};

use super::lines::for_each_line;
use crate::model::coupling::KneeCoupling;
use crate::params::LegConfig;

/// The CSV header line (m for the translations, rad for the flexion).
pub const HEADER: &str = "knee_flexion,knee_sliding,knee_medial,knee_gap";

/// How many values were evaluated and how many refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Counts {
    /// Values evaluated (rows written).
    pub evaluated: usize,
    /// Values refused (lines written on the error stream).
    pub rejected: usize,
}

/// One knee flexion (rad): any finite number; outside the knots the curves are flat.
fn parse_flexion(text: &str) -> Result<f64, String> {
    let v = text
        .parse::<f64>()
        .map_err(|_| format!("'{text}' is not a number (knee flexion in rad)"))?;
    if !v.is_finite() {
        return Err(format!("'{text}' is not a finite number"));
    }
    Ok(v)
}

struct Evaluator<'a, O, E> {
    curves: &'a KneeCoupling,
    out: O,
    errors: E,
    counts: Counts,
}

impl<O: Write, E: Write> Evaluator<'_, O, E> {
    /// One row for a value, or one line on `errors` saying which input (`what`) and why.
    fn push(&mut self, what: &str, value: Result<f64, String>) -> std::io::Result<()> {
        match value {
            Ok(x) => {
                let [s, m, g] = self.curves.eval(x);
                self.counts.evaluated += 1;
                writeln!(self.out, "{x},{s},{m},{g}")
            }
            Err(why) => {
                self.counts.rejected += 1;
                writeln!(self.errors, "{what}: {why}")
            }
        }
    }
}

/// Evaluates the curves of `config` at each comma-separated value of `list`, or, with
/// no list, at each non-empty, non-`#` line of `input`. A refused value (not a finite
/// number, an empty list item, a line that is not UTF-8 or longer than
/// [`MAX_LINE_BYTES`](super::fk::MAX_LINE_BYTES)) is reported on `errors` with its position and the run goes on;
/// the rows of the others are written in order.
pub fn run(
    config: &LegConfig,
    list: Option<&str>,
    input: impl BufRead,
    out: impl Write,
    errors: impl Write,
) -> anyhow::Result<Counts> {
    let curves = config.knee_coupling()?;
    let mut ev = Evaluator {
        curves: &curves,
        out,
        errors,
        counts: Counts {
            evaluated: 0,
            rejected: 0,
        },
    };
    writeln!(ev.out, "{HEADER}")?;
    match list {
        Some(list) => {
            for (i, item) in list.split(',').enumerate() {
                let item = item.trim();
                let value = if item.is_empty() {
                    Err("empty (nothing between commas)".to_owned())
                } else {
                    parse_flexion(item)
                };
                ev.push(&format!("--flexion value {}", i + 1), value)?;
            }
        }
        None => for_each_line(input, "", |n, text| {
            ev.push(&format!("line {n}"), text.and_then(parse_flexion))
        })?,
    }
    ev.out.flush()?;
    ev.errors.flush()?;
    Ok(ev.counts)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cli::fk::MAX_LINE_BYTES;

    fn run_str(list: Option<&str>, input: &[u8]) -> (Vec<String>, String, Counts) {
        let (mut out, mut err) = (Vec::new(), Vec::new());
        let counts = run(&LegConfig::builtin(), list, input, &mut out, &mut err).unwrap();
        let out = String::from_utf8(out).unwrap();
        (
            out.lines().map(str::to_owned).collect(),
            String::from_utf8(err).unwrap(),
            counts,
        )
    }

    #[test]
    fn knots_and_outside_values_give_the_configured_knot_values() {
        // Built-in knots: (0, 0), (1.5114551322270893, 0.0145), (2.0943951023931953,
        // 0.021); medial and gap all zero.
        let (rows, err, counts) =
            run_str(Some("0, 1.5114551322270893,2.0943951023931953,-1,3"), b"");
        assert_eq!(err, "");
        assert_eq!(
            counts,
            Counts {
                evaluated: 5,
                rejected: 0
            }
        );
        assert_eq!(
            rows,
            [
                HEADER,
                "0,0,0,0",
                "1.5114551322270893,0.0145,0,0",
                "2.0943951023931953,0.021,0,0",
                "-1,0,0,0",
                "3,0.021,0,0",
            ]
        );
    }

    #[test]
    fn bad_values_are_reported_by_position_and_the_run_goes_on() {
        let (rows, err, counts) = run_str(Some("0,,x,NaN,inf,3"), b"");
        assert_eq!(rows, [HEADER, "0,0,0,0", "3,0.021,0,0"]);
        assert_eq!(
            err,
            "--flexion value 2: empty (nothing between commas)\n\
             --flexion value 3: 'x' is not a number (knee flexion in rad)\n\
             --flexion value 4: 'NaN' is not a finite number\n\
             --flexion value 5: 'inf' is not a finite number\n"
        );
        assert_eq!(counts.rejected, 4);

        let mut input = b"# flexion\n0\n\n  2.0943951023931953  \n1 2\n\xff\n".to_vec();
        input.extend(std::iter::repeat_n(b'1', MAX_LINE_BYTES + 1));
        input.extend(b"\n-1");
        let (rows, err, counts) = run_str(None, &input);
        assert_eq!(
            rows,
            [
                HEADER,
                "0,0,0,0",
                "2.0943951023931953,0.021,0,0",
                "-1,0,0,0"
            ]
        );
        assert_eq!(
            err,
            "line 5: '1 2' is not a number (knee flexion in rad)\n\
             line 6: not UTF-8 text (invalid byte at column 1)\n\
             line 7: longer than 65536 bytes; skipped\n"
        );
        assert_eq!(
            counts,
            Counts {
                evaluated: 3,
                rejected: 3
            }
        );
    }
}
