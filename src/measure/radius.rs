//! The radius that holds a zero-mean 3-D Gaussian error with a given probability.
//!
//! With covariance eigenvalues λ₁, λ₂, λ₃ the error's squared norm is a weighted sum of
//! three χ²₁, which has no closed-form quantile. Written as a direction u on the unit
//! sphere and an independent χ₃ length, `P(‖e‖ ≤ r) = E_u[F₃(r² / q(u))]` with
//! `q(u) = Σ λₖ uₖ²` and F₃ the χ²₃ distribution function. The average over u is taken on
//! one octant (the integrand is even in each axis) by a 16 × 16 Gauss–Legendre rule in
//! (cos θ, φ), and r is found by Newton's method inside the bracket the smallest and largest
//! eigenvalue give. No allocation.

use std::f64::consts::{FRAC_PI_2, PI};
use std::sync::OnceLock;

use nalgebra::Matrix3;

/// Gauss–Legendre nodes per axis.
const NODES: usize = 16;

/// Gauss–Legendre nodes and weights on [0, 1].
fn gauss_legendre() -> &'static [(f64, f64); NODES] {
    static RULE: OnceLock<[(f64, f64); NODES]> = OnceLock::new();
    RULE.get_or_init(|| {
        let mut rule = [(0.0, 0.0); NODES];
        let n = NODES as f64;
        for (i, slot) in rule.iter_mut().enumerate() {
            // Newton's method on the Legendre polynomial P_n from the usual first guess.
            let mut x = (PI * (i as f64 + 0.75) / (n + 0.5)).cos();
            let mut dp = 1.0;
            for _ in 0..100 {
                let (mut p0, mut p1) = (1.0, x);
                for k in 2..=NODES {
                    let k = k as f64;
                    (p0, p1) = (p1, ((2.0 * k - 1.0) * x * p1 - (k - 1.0) * p0) / k);
                }
                dp = n * (x * p1 - p0) / (x * x - 1.0);
                let step = p1 / dp;
                x -= step;
                if step.abs() < 1e-15 {
                    break;
                }
            }
            let w = 2.0 / ((1.0 - x * x) * dp * dp);
            // From [−1, 1] to [0, 1].
            *slot = ((x + 1.0) / 2.0, w / 2.0);
        }
        rule
    })
}

/// The χ²₃ distribution function.
fn chi2_3_cdf(x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if !x.is_finite() {
        return 1.0;
    }
    libm::erf((x / 2.0).sqrt()) - (2.0 * x / PI).sqrt() * (-x / 2.0).exp()
}

/// The χ²₃ density.
fn chi2_3_pdf(x: f64) -> f64 {
    if x <= 0.0 || !x.is_finite() {
        return 0.0;
    }
    (x / (2.0 * PI)).sqrt() * (-x / 2.0).exp()
}

/// `P(‖e‖ ≤ r)` and its derivative in r, for eigenvalues `l`.
fn cdf(l: &[f64; 3], r: f64) -> (f64, f64) {
    let (mut p, mut dp) = (0.0, 0.0);
    let r2 = r * r;
    for &(mu, wm) in gauss_legendre() {
        let s2 = 1.0 - mu * mu;
        for &(t, wp) in gauss_legendre() {
            let phi = FRAC_PI_2 * t;
            let (s, c) = phi.sin_cos();
            let q = l[0] * s2 * c * c + l[1] * s2 * s * s + l[2] * mu * mu;
            let w = wm * wp;
            if q > 0.0 {
                p += w * chi2_3_cdf(r2 / q);
                dp += w * chi2_3_pdf(r2 / q) * 2.0 * r / q;
            } else {
                p += w;
            }
        }
    }
    (p, dp)
}

/// The radius (m) within which an error of covariance `cov` (m²) lies with probability
/// `p` (0 < p < 1). NaN for a covariance that is not finite.
pub fn radius(cov: &Matrix3<f64>, p: f64) -> f64 {
    if !(cov.iter().all(|x| x.is_finite()) && 0.0 < p && p < 1.0) {
        return f64::NAN;
    }
    let sym = (cov + cov.transpose()) / 2.0;
    let e = sym.symmetric_eigenvalues();
    let l = [e[0].max(0.0), e[1].max(0.0), e[2].max(0.0)];
    let (lo_l, hi_l) = (l[0].min(l[1]).min(l[2]), l[0].max(l[1]).max(l[2]));
    if hi_l == 0.0 {
        return 0.0;
    }
    // The isotropic cases bracket the radius: P grows as any eigenvalue shrinks.
    let c = chi2_3_quantile(p);
    let (mut lo, mut hi) = ((c * lo_l).sqrt(), (c * hi_l).sqrt());
    let mut r = (c * (l[0] + l[1] + l[2]) / 3.0).sqrt().clamp(lo, hi);
    for _ in 0..60 {
        let (f, df) = cdf(&l, r);
        let g = f - p;
        if g.abs() < 1e-12 {
            break;
        }
        if g > 0.0 {
            hi = r;
        } else {
            lo = r;
        }
        let newton = r - g / df;
        r = if df > 0.0 && newton > lo && newton < hi {
            newton
        } else {
            (lo + hi) / 2.0
        };
    }
    r
}

/// The χ²₃ quantile of `p`, by Newton's method with bisection as the safeguard.
fn chi2_3_quantile(p: f64) -> f64 {
    let (mut lo, mut hi, mut x) = (0.0, 200.0, 3.0);
    for _ in 0..100 {
        let g = chi2_3_cdf(x) - p;
        if g.abs() < 1e-14 {
            break;
        }
        if g > 0.0 {
            hi = x;
        } else {
            lo = x;
        }
        let newton = x - g / chi2_3_pdf(x);
        x = if newton > lo && newton < hi {
            newton
        } else {
            (lo + hi) / 2.0
        };
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{UnitQuaternion, Vector3};
    use rand::rngs::StdRng;
    use rand::{Rng, SeedableRng};

    #[test]
    fn an_isotropic_error_gives_the_chi_square_quantile() {
        // χ²₃ at 0.99 is 11.344866730144373 (tables); at 0.5, 2.365973884375338.
        for (p, q) in [(0.99, 11.344866730144373f64), (0.5, 2.365973884375338)] {
            let s = 2e-3;
            let r = radius(&(Matrix3::identity() * s * s), p);
            assert!((r - s * q.sqrt()).abs() < 1e-9 * s, "{p}: {r}");
        }
    }

    #[test]
    fn a_one_dimensional_error_gives_the_normal_quantile() {
        // P(|z| ≤ 2.5758293035489004) = 0.99 for a standard normal z.
        let r = radius(&Matrix3::from_diagonal(&Vector3::new(0.0, 9.0, 0.0)), 0.99);
        assert!((r - 3.0 * 2.5758293035489004).abs() < 1e-6, "{r}");
    }

    #[test]
    fn a_monte_carlo_of_an_elongated_error_finds_99_percent_inside() {
        let rot = UnitQuaternion::from_euler_angles(0.4, -1.0, 2.0).to_rotation_matrix();
        let d = Vector3::new(4e-3, 1e-3, 0.2e-3);
        let cov =
            rot.matrix() * Matrix3::from_diagonal(&d.component_mul(&d)) * rot.matrix().transpose();
        let r = radius(&cov, 0.99);
        let mut rng = StdRng::seed_from_u64(99);
        let n = 400_000;
        let inside = (0..n)
            .filter(|_| {
                let z = Vector3::from_fn(|_, _| {
                    let (a, b): (f64, f64) = (rng.gen(), rng.gen());
                    (-2.0 * (1.0 - a).ln()).sqrt() * (std::f64::consts::TAU * b).cos()
                });
                (rot * d.component_mul(&z)).norm() <= r
            })
            .count();
        // The binomial standard deviation at 0.99 over 400,000 draws is 0.00016.
        let frac = inside as f64 / n as f64;
        assert!((frac - 0.99).abs() < 0.0008, "{frac}");
        // Beside the isotropic bracket: well inside it.
        let c: f64 = 11.344866730144373;
        assert!(r > (c * 0.2e-3 * 0.2e-3).sqrt() && r < (c * 4e-3 * 4e-3).sqrt());
    }

    #[test]
    fn a_non_finite_covariance_gives_nan_and_zero_gives_zero() {
        assert!(radius(&Matrix3::repeat(f64::NAN), 0.99).is_nan());
        assert_eq!(radius(&Matrix3::zeros(), 0.99), 0.0);
    }
}
