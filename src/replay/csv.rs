//! `errors.csv`: one row per paired sample; columns named as the node's `ModelError`
//! fields. Metres, radians, seconds; floats in shortest round-trip form.
//!
//! Each column's name and value are one `serialize_field` call of `Record`, and the
//! header is what `csv` writes from those names, so the two cannot fall out of step. The
//! impl is by hand rather than derived because the joint columns take their names from
//! [`crate::model::JOINT_NAMES`] (a derived struct would need a second copy of them, and `csv` cannot
//! flatten a nested struct into header columns).

use std::fmt;
use std::io::{self, Write};

use serde::ser::{SerializeStruct, Serializer};
use serde::Serialize;

use super::Row;
use crate::model::{Joint, JOINT_COUNT};

/// The column names, in order.
pub fn header() -> io::Result<Vec<String>> {
    // A record's values don't matter here, only the names `csv` writes above it.
    let mut w = csv::Writer::from_writer(Vec::new());
    w.serialize(Record::default())?;
    let bytes = w.into_inner().map_err(|e| e.into_error())?;
    let mut r = csv::Reader::from_reader(bytes.as_slice());
    Ok(r.headers()?.iter().map(str::to_owned).collect())
}

/// Writes the header and one row per sample of `rows` as CSV to `out`.
pub fn write(rows: &[Row], out: impl Write) -> io::Result<()> {
    // The header is written on its own so that a replay with no rows still has one.
    let mut w = csv::WriterBuilder::new()
        .has_headers(false)
        .from_writer(out);
    w.write_record(header()?)?;
    for r in rows {
        w.serialize(Record::from(r))?;
    }
    w.flush()
}

/// One row's values, as written.
#[derive(Debug, Default)]
struct Record {
    t: f64,
    angles: [f64; JOINT_COUNT],
    knee_error: [f64; 3],
    knee_error_norm: f64,
    foot_error: [f64; 3],
    foot_error_norm: f64,
    foot_error_coupled_norm: f64,
    uncertainty_bound: f64,
    within_bound: bool,
    stamp_ns: i64,
    out_of_limits: [bool; JOINT_COUNT],
}

impl From<&Row> for Record {
    fn from(r: &Row) -> Self {
        let m = &r.m;
        Record {
            t: r.t,
            angles: m.angles.0,
            knee_error: m.knee_error.into(),
            knee_error_norm: m.knee_error_norm,
            foot_error: m.foot_error.into(),
            foot_error_norm: m.foot_error_norm,
            foot_error_coupled_norm: m.foot_error_coupled_norm,
            uncertainty_bound: m.uncertainty_bound,
            within_bound: m.within_bound,
            stamp_ns: r.stamp_ns,
            out_of_limits: m.out_of_limits,
        }
    }
}

impl Serialize for Record {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut st = s.serialize_struct("Record", 1 + JOINT_COUNT + 12)?;
        st.serialize_field("t", &Float(self.t))?;
        for j in Joint::ALL {
            st.serialize_field(j.name(), &Float(self.angles[j.index()]))?;
        }
        let [x, y, z] = self.knee_error;
        st.serialize_field("knee_error_x", &Float(x))?;
        st.serialize_field("knee_error_y", &Float(y))?;
        st.serialize_field("knee_error_z", &Float(z))?;
        st.serialize_field("knee_error_norm", &Float(self.knee_error_norm))?;
        let [x, y, z] = self.foot_error;
        st.serialize_field("foot_error_x", &Float(x))?;
        st.serialize_field("foot_error_y", &Float(y))?;
        st.serialize_field("foot_error_z", &Float(z))?;
        st.serialize_field("foot_error_norm", &Float(self.foot_error_norm))?;
        st.serialize_field(
            "foot_error_coupled_norm",
            &Float(self.foot_error_coupled_norm),
        )?;
        st.serialize_field("uncertainty_bound", &Float(self.uncertainty_bound))?;
        st.serialize_field("within_bound", &self.within_bound)?;
        st.serialize_field("stamp", &Stamp(self.stamp_ns))?;
        st.serialize_field("out_of_limits", &OutOfLimits(&self.out_of_limits))?;
        st.end()
    }
}

/// A float in Rust's shortest round-trip `Display` form (`1`, `0.000057517…`), not the
/// exponent form `csv` would write (`1.0`, `5.7517e-5`): the file's format predates
/// the `csv` writer and its readers are kept byte-for-byte.
struct Float(f64);

impl Serialize for Float {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(&self.0)
    }
}

/// The header stamp as seconds with nanosecond digits, exactly (no float rounding).
struct Stamp(i64);

impl fmt::Display for Stamp {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let s = self.0.div_euclid(1_000_000_000);
        let ns = self.0.rem_euclid(1_000_000_000);
        write!(f, "{s}.{ns:09}")
    }
}

impl Serialize for Stamp {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

/// The joints outside their limits, `;`-separated, in canonical order.
struct OutOfLimits<'a>(&'a [bool; JOINT_COUNT]);

impl fmt::Display for OutOfLimits<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut names = Joint::ALL
            .iter()
            .filter(|j| self.0[j.index()])
            .map(|j| j.name());
        if let Some(first) = names.next() {
            f.write_str(first)?;
            for n in names {
                write!(f, ";{n}")?;
            }
        }
        Ok(())
    }
}

impl Serialize for OutOfLimits<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::JOINT_NAMES;

    #[test]
    fn header_is_the_documented_column_list() {
        let want = [
            "t",
            "body_align",
            "hip_flexion",
            "hip_adduction",
            "hip_rotation",
            "knee_flexion",
            "knee_sliding",
            "knee_varus",
            "knee_medial",
            "knee_gap",
            "knee_rotation",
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
        ];
        assert_eq!(header().unwrap(), want);
        assert_eq!(&header().unwrap()[1..=JOINT_COUNT], JOINT_NAMES);
    }

    #[test]
    fn values_are_written_as_before() {
        let mut rec = Record {
            t: 1_700_000_000.0,
            stamp_ns: -1_500_000_001,
            within_bound: true,
            ..Record::default()
        };
        rec.angles[1] = 1.0373659652927731;
        rec.knee_error = [5.7517078735336554e-5, -0.5, 1e21];
        rec.foot_error_norm = f64::NAN;
        rec.out_of_limits[4] = true;
        rec.out_of_limits[8] = true;
        let mut w = csv::WriterBuilder::new()
            .has_headers(false)
            .from_writer(Vec::new());
        w.serialize(&rec).unwrap();
        let line = String::from_utf8(w.into_inner().unwrap()).unwrap();
        assert_eq!(
            line,
            "1700000000,0,1.0373659652927731,0,0,0,0,0,0,0,0,\
             0.000057517078735336554,-0.5,1000000000000000000000,0,\
             0,0,0,NaN,0,0,true,-2.499999999,knee_flexion;knee_gap\n"
        );
        rec.out_of_limits = [false; JOINT_COUNT];
        let mut w = csv::WriterBuilder::new()
            .has_headers(false)
            .from_writer(Vec::new());
        w.serialize(&rec).unwrap();
        let line = String::from_utf8(w.into_inner().unwrap()).unwrap();
        assert!(line.ends_with(",true,-2.499999999,\n"), "{line}");
    }

    #[test]
    fn no_rows_still_has_a_header() {
        let mut out = Vec::new();
        write(&[], &mut out).unwrap();
        let text = String::from_utf8(out).unwrap();
        assert_eq!(text, format!("{}\n", header().unwrap().join(",")));
    }
}
