//! Seeded randomness that gives the same numbers on every machine: ChaCha8 (its output
//! is specified, unlike `StdRng`'s), uniform doubles from the top 53 bits, and Gaussians
//! by Box–Muller with `libm` (musl's maths, not the platform's).

use nalgebra::{Matrix3, Rotation3, Vector3};
use rand_chacha::rand_core::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::geometry::axis_angle;

pub(crate) struct Random(ChaCha8Rng);

impl Random {
    /// Stream `stream` of `seed`: independent sequences for set-up and per-sample noise,
    /// so a longer session keeps the same patient.
    pub(crate) fn new(seed: u64, stream: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(stream);
        Self(rng)
    }

    /// Uniform in [0, 1).
    pub(crate) fn uniform(&mut self) -> f64 {
        (self.0.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in [lo, hi).
    pub(crate) fn between(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }

    /// Standard normal.
    pub(crate) fn gaussian(&mut self) -> f64 {
        let u1 = 1.0 - self.uniform(); // (0, 1]: ln is finite
        let u2 = self.uniform();
        libm::sqrt(-2.0 * libm::log(u1)) * libm::cos(std::f64::consts::TAU * u2)
    }

    pub(crate) fn gaussian3(&mut self, sigma: f64) -> Vector3<f64> {
        Vector3::new(self.gaussian(), self.gaussian(), self.gaussian()) * sigma
    }

    /// A direction uniform on the sphere.
    pub(crate) fn unit_vector(&mut self) -> Vector3<f64> {
        loop {
            let v = self.gaussian3(1.0);
            let n = v.norm();
            if n > 1e-9 {
                return v / n;
            }
        }
    }

    /// A rotation uniform over SO(3) (a normalised Gaussian quaternion).
    pub(crate) fn rotation(&mut self) -> Rotation3<f64> {
        let (w, v) = loop {
            let w = self.gaussian();
            let v = self.gaussian3(1.0);
            let n = (w * w + v.norm_squared()).sqrt();
            if n > 1e-9 {
                break (w / n, v / n);
            }
        };
        // Unit quaternion to matrix, spelled out so no library picks the formula.
        let (x, y, z) = (v.x, v.y, v.z);
        Rotation3::from_matrix_unchecked(Matrix3::new(
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - w * z),
            2.0 * (x * z + w * y),
            2.0 * (x * y + w * z),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - w * x),
            2.0 * (x * z - w * y),
            2.0 * (y * z + w * x),
            1.0 - 2.0 * (x * x + y * y),
        ))
    }

    /// A rotation by an angle uniform in [lo, hi) (rad) about a uniform axis.
    pub(crate) fn rotation_by(&mut self, lo: f64, hi: f64) -> Rotation3<f64> {
        let axis = self.unit_vector();
        axis_angle(&(axis * self.between(lo, hi)))
    }
}
