//! Knee curves against closed forms: the fit of a quadratic is its L2 projection on the
//! hat basis, constants and lines are exact, knots without data keep the prior bit for
//! bit, and PCHIP through the fitted knots follows the curve.

use leg_dh::calibrate::{KneeCurves, KneeEstimate, DEFAULT_PRIOR_WEIGHT};
use leg_dh::model::SlidingCurve;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

const DEG: f64 = std::f64::consts::PI / 180.0;

fn gaussian(rng: &mut StdRng) -> f64 {
    let u1: f64 = 1.0 - rng.gen::<f64>();
    let u2: f64 = rng.gen();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// Knots every 10° from −5° to 135°.
fn grid() -> Vec<f64> {
    (0..15).map(|k| (-5.0 + 10.0 * k as f64) * DEG).collect()
}

/// Two-point Gauss–Legendre nodes on `per` equal sub-intervals of every knot interval:
/// equal weights, and exact for the cubics the hat-basis normal equations integrate, so
/// the discrete fit is the continuous L2 projection.
fn gauss_flexions(knots: &[f64], per: usize) -> Vec<f64> {
    let off = 0.5 / 3f64.sqrt();
    let mut out = Vec::new();
    for w in knots.windows(2) {
        let h = (w[1] - w[0]) / per as f64;
        for j in 0..per {
            let mid = w[0] + (j as f64 + 0.5) * h;
            out.push(mid - off * h);
            out.push(mid + off * h);
        }
    }
    out
}

/// The hat-basis curve through `values` at `knots`, flat outside.
fn hat(knots: &[f64], values: &[f64], x: f64) -> f64 {
    let last = knots.len() - 1;
    if x <= knots[0] {
        return values[0];
    }
    if x >= knots[last] {
        return values[last];
    }
    let k = knots.windows(2).position(|w| x <= w[1]).unwrap();
    let t = (x - knots[k]) / (knots[k + 1] - knots[k]);
    (1.0 - t) * values[k] + t * values[k + 1]
}

fn fit_knee(
    knots: &[f64],
    prior: [&[f64]; 3],
    weight: f64,
    samples: impl IntoIterator<Item = (f64, [f64; 3])>,
) -> KneeEstimate {
    let mut curves = KneeCurves::new(knots, prior)
        .unwrap()
        .with_prior_weight(weight)
        .unwrap();
    for (flexion, t) in samples {
        curves.update(flexion, t);
    }
    curves.estimate()
}

#[test]
fn quadratic_sliding_gives_its_l2_projection_constant_and_linear_are_exact() {
    let knots = grid();
    let h = 10.0 * DEG;
    let (a, b, c) = (0.006, 0.001, -0.0005);
    let sliding = |f: f64| a * f * f + b * f + c;
    let medial = |_: f64| 0.0012;
    let gap = |f: f64| 0.0004 + 0.0003 * f;
    let flexions = gauss_flexions(&knots, 25);
    // A prior far from the data, with a weight that no longer counts.
    let prior = vec![0.01; knots.len()];
    let e = fit_knee(
        &knots,
        [&prior, &prior, &prior],
        1e-12,
        flexions
            .iter()
            .map(|&f| (f, [sliding(f), medial(f), gap(f)])),
    );
    // The L2 projection of a quadratic on a uniform hat basis: every knot, the end
    // knots too, sits f''h²/12 below the curve (linear parts are reproduced).
    for (k, &x) in knots.iter().enumerate() {
        let want = sliding(x) - a * h * h / 6.0;
        assert!(
            (e.curves[0][k] - want).abs() < 1e-9,
            "knot {k}: {} vs {want}",
            e.curves[0][k]
        );
        assert!(
            (e.curves[1][k] - 0.0012).abs() < 1e-12,
            "{}",
            e.curves[1][k]
        );
        assert!(
            (e.curves[2][k] - gap(x)).abs() < 1e-12,
            "{}",
            e.curves[2][k]
        );
    }
    // RMS from the accumulated quadratic form equals the residual summed directly, and
    // the L2 residual's closed form |a|h²/√180 (Gauss-2 is not exact for its square).
    let direct = (flexions
        .iter()
        .map(|&f| (sliding(f) - hat(&knots, &e.curves[0], f)).powi(2))
        .sum::<f64>()
        / flexions.len() as f64)
        .sqrt();
    assert!(
        (e.rms[0] - direct).abs() < 1e-12,
        "{} vs {direct}",
        e.rms[0]
    );
    let closed = a * h * h / 180f64.sqrt();
    assert!(
        (e.rms[0] / closed - 1.0).abs() < 1e-3,
        "{} vs {closed}",
        e.rms[0]
    );
    assert!(e.rms[1] < 1e-9 && e.rms[2] < 1e-9, "{:?}", e.rms);
    assert_eq!(e.samples, flexions.len() as u64);
    assert_eq!(e.per_interval_samples, vec![50; 14]);
    assert_eq!(e.per_knot_samples[0], 50);
    assert_eq!(e.per_knot_samples[1], 100);
    assert!(e.prior_only.iter().all(|&p| !p));
    assert_eq!(e.outside, (0, 0));
}

#[test]
fn with_no_samples_in_a_flexion_range_the_prior_is_returned_there() {
    let knots = grid();
    let default =
        SlidingCurve::new(&[0.0, 86.6 * DEG, 120.0 * DEG], &[0.0, 0.0145, 0.021]).unwrap();
    let prior_sliding: Vec<f64> = knots.iter().map(|&x| default.eval(x)).collect();
    let prior_medial = vec![0.0005; knots.len()];
    let prior_gap = vec![0.001; knots.len()];
    // This knee slides more, sits 1 mm medial and has no gap; data from 30° to 70° only.
    let mut rng = StdRng::seed_from_u64(7);
    let samples: Vec<(f64, [f64; 3])> = (0..=4000)
        .map(|i| {
            let f = (30.0 + 40.0 * i as f64 / 4000.0) * DEG;
            let noise = 0.05e-3 * gaussian(&mut rng);
            (f, [0.012 * f + noise, -0.001 + noise, noise])
        })
        .collect();
    let e = fit_knee(
        &knots,
        [&prior_sliding, &prior_medial, &prior_gap],
        DEFAULT_PRIOR_WEIGHT,
        samples,
    );
    let untouched = |x: f64| !(25.0 * DEG - 1e-9..=75.0 * DEG + 1e-9).contains(&x);
    for (k, &x) in knots.iter().enumerate() {
        assert_eq!(e.prior_only[k], untouched(x), "knot {k} at {}°", x / DEG);
        if untouched(x) {
            assert_eq!(e.curves[0][k], prior_sliding[k]);
            assert_eq!(e.curves[1][k], prior_medial[k]);
            assert_eq!(e.curves[2][k], prior_gap[k]);
            assert_eq!(e.per_knot_samples[k], 0);
        } else if (35.0 * DEG..=65.0 * DEG).contains(&x) {
            // Inside the data: the data's curve, to the noise.
            assert!((e.curves[0][k] - 0.012 * x).abs() < 0.02e-3, "{k}");
            assert!((e.curves[1][k] + 0.001).abs() < 0.02e-3, "{k}");
            assert!(e.curves[2][k].abs() < 0.02e-3, "{k}");
        }
    }
    let (from, to) = e.coverage.unwrap();
    assert!((from - 30.0 * DEG).abs() < 1e-12 && (to - 70.0 * DEG).abs() < 1e-12);
    assert_eq!(
        e.require_coverage(90.0 * DEG).unwrap_err().to_string(),
        "flexion covered 30–70° only (needs a span of ≥ 90°)"
    );
    assert_eq!(e.require_coverage(40.0 * DEG - 1e-9), Ok((from, to)));
    for (rms, want) in e.rms.iter().zip([0.05e-3; 3]) {
        assert!((rms / want - 1.0).abs() < 0.1, "{:?}", e.rms);
    }
}

#[test]
fn non_finite_samples_are_ignored_and_counted() {
    let knots = grid();
    let zeros = vec![0.0; knots.len()];
    let mut curves = KneeCurves::new(&knots, [&zeros, &zeros, &zeros]).unwrap();
    curves.update(0.5, [0.01, 0.0, 0.0]);
    let before = curves.estimate();
    curves.update(f64::NAN, [0.01, 0.0, 0.0]);
    curves.update(0.5, [f64::INFINITY, 0.0, 0.0]);
    curves.update(0.5, [0.0, 0.0, f64::NAN]);
    let after = curves.estimate();
    assert_eq!((after.samples, after.rejected), (1, 3));
    assert_eq!(after.curves, before.curves);
    let empty = KneeCurves::new(&knots, [&zeros, &zeros, &zeros])
        .unwrap()
        .estimate();
    assert_eq!(empty.coverage, None);
    assert_eq!(empty.rms, [0.0; 3]);
    assert_eq!(
        empty.require_coverage(0.0).unwrap_err().to_string(),
        "no knee flexion samples"
    );
}

/// The model evaluates the fitted knots with PCHIP, not the hat basis the fit assumes:
/// for a sliding of 27 mm over 120° (a·θ²) and knots every 10°, the cubic through the
/// fitted knots stays within 0.08 mm of the true curve.
#[test]
fn pchip_through_the_fitted_knots_follows_a_27_mm_sliding() {
    let knots: Vec<f64> = (0..=12).map(|k| (10.0 * k as f64) * DEG).collect();
    let a = 0.027 / (120.0 * DEG).powi(2);
    let truth = |f: f64| a * f * f;
    let zeros = vec![0.0; knots.len()];
    let e = fit_knee(
        &knots,
        [&zeros, &zeros, &zeros],
        1e-9,
        (0..=12_000).map(|i| {
            let f = i as f64 * 0.01 * DEG;
            (f, [truth(f), 0.0, 0.0])
        }),
    );
    let pchip = SlidingCurve::new(&knots, &e.curves[0]).unwrap();
    let (mut worst_pchip, mut worst_hat) = (0.0f64, 0.0f64);
    for i in 0..=120_000 {
        let f = i as f64 * 0.001 * DEG;
        worst_pchip = worst_pchip.max((pchip.eval(f) - truth(f)).abs());
        worst_hat = worst_hat.max((hat(&knots, &e.curves[0], f) - truth(f)).abs());
    }
    eprintln!(
        "max |PCHIP − truth| {:.4} mm, max |hat − truth| {:.4} mm",
        1e3 * worst_pchip,
        1e3 * worst_hat
    );
    assert!(worst_pchip < 0.08e-3, "{worst_pchip}");
    assert!(worst_hat < 0.08e-3, "{worst_hat}");
}
