//! The paper's figures from a replay, as SVG (no font files needed):
//! Figure 11 (hip angles with the knee error), Figure 12 (knee angles with the foot
//! errors and e_max), Figure 7 (knee and foot workspaces, measured and model, in W).

use std::path::Path;

use plotters::prelude::*;

use super::Row;
use crate::model::Joint;
use crate::plot::{legend, panel, PlotResult};

/// At most this many points per series: a 3.58 min session at 120 Hz is 25,776 samples,
/// more than a figure can show, and the SVG stays small.
const MAX_POINTS: usize = 4000;

fn stride(n: usize) -> usize {
    n.div_ceil(MAX_POINTS).max(1)
}

fn range(values: impl Iterator<Item = f64>) -> std::ops::Range<f64> {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    if !lo.is_finite() || !hi.is_finite() {
        return 0.0..1.0;
    }
    let pad = ((hi - lo) * 0.05).max(1e-6);
    (lo - pad)..(hi + pad)
}

struct Series<'a> {
    label: &'a str,
    color: RGBColor,
    value: Box<dyn Fn(&Row) -> f64 + 'a>,
}

fn time_panel(
    area: &DrawingArea<SVGBackend, plotters::coord::Shift>,
    rows: &[Row],
    caption: &str,
    y_desc: &str,
    series: &[Series],
) -> PlotResult {
    let t0 = rows.first().map_or(0.0, |r| r.t);
    let step = stride(rows.len());
    let x = range(rows.iter().map(|r| r.t - t0));
    let y = range(
        series
            .iter()
            .flat_map(|s| rows.iter().step_by(step).map(|r| (s.value)(r))),
    );
    let mut chart = panel(area, caption, (x, "time (s)"), (y, y_desc))?;
    for s in series {
        let color = s.color;
        chart
            .draw_series(LineSeries::new(
                rows.iter().step_by(step).map(|r| (r.t - t0, (s.value)(r))),
                color.stroke_width(1),
            ))?
            .label(s.label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
    }
    legend(&mut chart)
}

fn deg(j: Joint) -> impl Fn(&Row) -> f64 {
    move |r: &Row| r.m.angles.get(j).to_degrees()
}

/// A titled panel of time series.
struct Panel<'a> {
    caption: &'a str,
    y_desc: &'a str,
    series: Vec<Series<'a>>,
}

/// Angles on top, errors below: the layout of the paper's Figures 11 and 12.
fn angles_over_errors(rows: &[Row], path: &Path, top: Panel, bottom: Panel) -> PlotResult {
    let root = SVGBackend::new(path, (1200, 800)).into_drawing_area();
    root.fill(&WHITE)?;
    let (upper, lower) = root.split_vertically(400);
    for (area, panel) in [(&upper, top), (&lower, bottom)] {
        time_panel(area, rows, panel.caption, panel.y_desc, &panel.series)?;
    }
    root.present()?;
    Ok(())
}

fn series<'a>(label: &'a str, color: RGBColor, value: impl Fn(&Row) -> f64 + 'a) -> Series<'a> {
    Series {
        label,
        color,
        value: Box::new(value),
    }
}

fn mm(f: fn(&Row) -> f64) -> impl Fn(&Row) -> f64 {
    move |r| f(r) * 1e3
}

/// Figure 11: hip flexion, adduction and internal rotation, with the knee error.
pub fn hip_angles(rows: &[Row], path: &Path) -> PlotResult {
    angles_over_errors(
        rows,
        path,
        Panel {
            caption: "Hip angles (measured)",
            y_desc: "angle (deg)",
            series: vec![
                series("hip flexion", RED, deg(Joint::HipFlexion)),
                series("hip adduction", BLUE, deg(Joint::HipAdduction)),
                series("hip internal rotation", GREEN, deg(Joint::HipRotation)),
            ],
        },
        Panel {
            caption: "Knee error, model − measured",
            y_desc: "error (mm)",
            series: vec![series("knee error", BLACK, mm(|r| r.m.knee_error_norm))],
        },
    )
}

/// Figure 12: knee flexion, varus and internal rotation, with the foot errors and e_max.
pub fn knee_angles(rows: &[Row], path: &Path) -> PlotResult {
    angles_over_errors(
        rows,
        path,
        Panel {
            caption: "Knee angles (measured)",
            y_desc: "angle (deg)",
            series: vec![
                series("knee flexion", RED, deg(Joint::KneeFlexion)),
                series("knee varus", BLUE, deg(Joint::KneeVarus)),
                series("tibial internal rotation", GREEN, deg(Joint::KneeRotation)),
            ],
        },
        Panel {
            caption: "Foot error, model − measured",
            y_desc: "error (mm)",
            series: vec![
                series(
                    "paper model (knee translations 0)",
                    RED,
                    mm(|r| r.m.foot_error_norm),
                ),
                series(
                    "coupled model (sliding = s(flexion))",
                    BLUE,
                    mm(|r| r.m.foot_error_coupled_norm),
                ),
                series(
                    "uncertainty bound e_max",
                    BLACK,
                    mm(|r| r.m.uncertainty_bound),
                ),
            ],
        },
    )
}

/// Figure 7: knee and foot workspaces in W (mm), sagittal (y–z) and frontal (x–z) views.
pub fn workspace(rows: &[Row], path: &Path) -> PlotResult {
    let root = SVGBackend::new(path, (1200, 600)).into_drawing_area();
    root.fill(&WHITE)?;
    let (left, right) = root.split_horizontally(600);
    let step = stride(rows.len());
    type Pick = fn(&Row) -> [f64; 3];
    let sets: [(&str, RGBColor, Pick); 4] = [
        ("knee measured", BLUE, |r| r.m.knee_measured_w.into()),
        ("knee model", CYAN, |r| r.m.knee_model_w.into()),
        ("foot measured", RED, |r| r.m.foot_measured_w.into()),
        ("foot model", MAGENTA, |r| r.m.foot_model_w.into()),
    ];
    for (area, (h, v), caption, x_desc) in [
        (
            &left,
            (1usize, 2usize),
            "Sagittal view (W)",
            "anterior y (mm)",
        ),
        (&right, (0, 2), "Frontal view (W)", "lateral x (mm)"),
    ] {
        let xs = range(
            sets.iter()
                .flat_map(|(_, _, f)| rows.iter().step_by(step).map(move |r| f(r)[h] * 1e3)),
        );
        let ys = range(
            sets.iter()
                .flat_map(|(_, _, f)| rows.iter().step_by(step).map(move |r| f(r)[v] * 1e3)),
        );
        let mut chart = panel(area, caption, (xs, x_desc), (ys, "superior z (mm)"))?;
        for (label, color, f) in sets {
            chart
                .draw_series(
                    rows.iter()
                        .step_by(step)
                        .map(|r| Circle::new((f(r)[h] * 1e3, f(r)[v] * 1e3), 1, color.filled())),
                )?
                .label(label)
                .legend(move |(x, y)| Circle::new((x + 10, y), 3, color.filled()));
        }
        legend(&mut chart)?;
    }
    root.present()?;
    Ok(())
}
