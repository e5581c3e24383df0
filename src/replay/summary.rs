//! `summary.json`: counts, skipped poses and why, and the distribution of each error.

use serde::Serialize;
use serde_json::{json, Value};

use super::{Counts, Row};
use crate::measure::uncertainty::UncertaintyBound;
use crate::measure::Body;
use crate::model::Joint;

/// min / median / mean / p99 / max of a series (m).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Stats {
    /// The smallest value.
    pub min: f64,
    /// The median (nearest rank).
    pub median: f64,
    /// The mean.
    pub mean: f64,
    /// The 99th percentile (nearest rank).
    pub p99: f64,
    /// The largest value.
    pub max: f64,
}

impl Stats {
    /// `None` for an empty series. Percentiles by nearest rank.
    pub fn of(values: impl Iterator<Item = f64>) -> Option<Stats> {
        let mut v: Vec<f64> = values.collect();
        if v.is_empty() {
            return None;
        }
        v.sort_by(f64::total_cmp);
        let rank = |p: f64| v[((p * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1];
        Some(Stats {
            min: v[0],
            median: rank(0.5),
            mean: v.iter().sum::<f64>() / v.len() as f64,
            p99: rank(0.99),
            max: v[v.len() - 1],
        })
    }
}

/// The summary document. `extra` carries optional sections (e.g. ground truth).
pub fn build(
    bag: &str,
    rows: &[Row],
    counts: &Counts,
    bound: &UncertaintyBound,
    extra: Vec<(&str, Value)>,
) -> Value {
    let per_body = |a: &[usize; 3]| -> Value {
        Body::ALL
            .iter()
            .map(|b| (b.name().to_owned(), json!(a[*b as usize])))
            .collect::<serde_json::Map<_, _>>()
            .into()
    };
    let stats = |f: fn(&Row) -> f64| json!(Stats::of(rows.iter().map(f)));
    let out_of_limits: serde_json::Map<String, Value> = Joint::ALL
        .iter()
        .map(|j| {
            let n = rows.iter().filter(|r| r.m.out_of_limits[j.index()]).count();
            (j.name().to_owned(), json!(n))
        })
        .collect();
    let within = rows.iter().filter(|r| r.m.within_bound).count();
    let mut doc = json!({
        "bag": bag,
        "units": "SI: metres, radians, seconds",
        "samples": rows.len(),
        "messages": per_body(&counts.messages),
        "skipped": {
            "unpaired": per_body(&counts.unpaired),
            "out_of_order": per_body(&counts.out_of_order),
            "invalid": counts.invalid,
            "total_poses": counts.unpaired.iter().sum::<usize>() + counts.out_of_order.iter().sum::<usize>(),
            "total_samples_invalid": counts.invalid.values().sum::<usize>(),
        },
        "uncertainty": {"tau1": bound.tau1, "tau2": bound.tau2, "e_max": bound.e_max,
                         "within_bound_is": "foot_error_coupled_norm <= e_max"},
        "within_bound": within,
        "within_bound_fraction": if rows.is_empty() { 0.0 } else { within as f64 / rows.len() as f64 },
        "errors": {
            "knee_error_norm": stats(|r| r.m.knee_error_norm),
            "foot_error_norm": stats(|r| r.m.foot_error_norm),
            "foot_error_coupled_norm": stats(|r| r.m.foot_error_coupled_norm),
        },
        "measured_knee_sliding": stats(|r| r.m.angles.get(Joint::KneeSliding)),
        "out_of_limits": out_of_limits,
    });
    if let Value::Object(map) = &mut doc {
        for (k, v) in extra {
            map.insert(k.to_owned(), v);
        }
    }
    doc
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stats_by_nearest_rank() {
        let s = Stats::of((1..=100).map(f64::from)).unwrap();
        assert_eq!((s.min, s.median, s.p99, s.max), (1.0, 50.0, 99.0, 100.0));
        assert!((s.mean - 50.5).abs() < 1e-12);
        assert_eq!(Stats::of(std::iter::empty()), None);
    }
}
