//! `errors.csv`: one row per paired sample; columns named as the node's `ModelError`
//! fields. Metres, radians, seconds; floats in shortest round-trip form.

use std::io::Write;

use super::Row;
use crate::model::{Joint, JOINT_NAMES};

pub fn header() -> String {
    let mut cols = vec!["t".to_owned()];
    cols.extend(JOINT_NAMES.iter().map(|s| s.to_string()));
    for c in [
        "knee_error_x",
        "knee_error_y",
        "knee_error_z",
        "knee_error_norm",
        "foot_error_x",
        "foot_error_y",
        "foot_error_z",
        "foot_error_norm",
        "foot_error_coupled_norm",
        "uncertainty_bound",
        "within_bound",
        "stamp",
        "out_of_limits",
    ] {
        cols.push(c.to_owned());
    }
    cols.join(",")
}

pub fn write(rows: &[Row], mut out: impl Write) -> std::io::Result<()> {
    writeln!(out, "{}", header())?;
    for r in rows {
        let m = &r.m;
        write!(out, "{}", r.t)?;
        for v in m.angles.0 {
            write!(out, ",{v}")?;
        }
        let (k, f) = (m.knee_error, m.foot_error);
        write!(
            out,
            ",{},{},{},{},{},{},{},{},{},{},{}",
            k.x,
            k.y,
            k.z,
            m.knee_error_norm,
            f.x,
            f.y,
            f.z,
            m.foot_error_norm,
            m.foot_error_coupled_norm,
            m.uncertainty_bound,
            m.within_bound
        )?;
        // Stamp as seconds with nanosecond digits, exactly.
        let s = r.stamp_ns.div_euclid(1_000_000_000);
        let ns = r.stamp_ns.rem_euclid(1_000_000_000);
        write!(out, ",{s}.{ns:09},")?;
        let mut first = true;
        for j in Joint::ALL {
            if m.out_of_limits[j.index()] {
                write!(out, "{}{}", if first { "" } else { ";" }, j.name())?;
                first = false;
            }
        }
        writeln!(out)?;
    }
    out.flush()
}
