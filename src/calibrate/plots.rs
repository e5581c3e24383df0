//! The calibration figure: each knee translation against knee flexion, the measured
//! samples with the fitted and the prior curves (SVG, no font files needed).

use std::path::Path;

use plotters::prelude::*;

use super::KneeEstimate;
use crate::model::SlidingCurve;
use crate::plot::{legend, panel, PlotResult};

/// At most this many sample points per panel: the SVG stays small.
const MAX_POINTS: usize = 500;

/// Three panels (sliding, medial, gap; mm) over flexion (deg).
pub fn knee_translations(
    path: &Path,
    measured: &[(f64, [f64; 3])],
    fit: &KneeEstimate,
) -> PlotResult {
    let prior = &fit.prior;
    let root = SVGBackend::new(path, (900, 1000)).into_drawing_area();
    root.fill(&WHITE)?;
    let panels = root.split_evenly((3, 1));
    let names = ["knee sliding", "knee medial", "knee gap"];
    let step = measured.len().div_ceil(MAX_POINTS).max(1);
    let deg = |x: f64| x.to_degrees();
    let (x_lo, x_hi) = fit
        .knots
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), k| {
            (a.min(deg(*k)), b.max(deg(*k)))
        });
    for (c, area) in panels.iter().enumerate() {
        let fitted = SlidingCurve::new(&fit.knots, &fit.curves[c])?;
        let prior_curve = SlidingCurve::new(&fit.knots, &prior[c])?;
        let xs: Vec<f64> = (0..=200)
            .map(|i| x_lo + (x_hi - x_lo) * f64::from(i) / 200.0)
            .collect();
        let ys = measured
            .iter()
            .step_by(step)
            .map(|(_, t)| t[c] * 1e3)
            .chain(xs.iter().map(|x| fitted.eval(x.to_radians()) * 1e3))
            .chain(xs.iter().map(|x| prior_curve.eval(x.to_radians()) * 1e3));
        let (lo, hi) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), y| {
            (a.min(y), b.max(y))
        });
        let pad = ((hi - lo) * 0.1).max(0.1);
        let mut chart = panel(
            area,
            &format!("{} against knee flexion", names[c]),
            (x_lo..x_hi, "knee flexion (deg)"),
            ((lo - pad)..(hi + pad), "mm"),
        )?;
        chart
            .draw_series(measured.iter().step_by(step).map(|(f, t)| {
                Circle::new((deg(*f), t[c] * 1e3), 1, RGBColor(150, 150, 150).filled())
            }))?
            .label("measured")
            .legend(|(x, y)| Circle::new((x + 10, y), 3, RGBColor(150, 150, 150).filled()));
        for (label, curve, color) in [
            ("fitted", &fitted, RGBColor(200, 30, 30)),
            ("prior (configured)", &prior_curve, RGBColor(30, 30, 200)),
        ] {
            chart
                .draw_series(LineSeries::new(
                    xs.iter().map(|x| (*x, curve.eval(x.to_radians()) * 1e3)),
                    color.stroke_width(2),
                ))?
                .label(label)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
        }
        legend(&mut chart)?;
    }
    root.present()?;
    Ok(())
}
