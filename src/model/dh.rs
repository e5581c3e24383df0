//! Standard Denavit–Hartenberg links, `A_i = Rz(θ)·Tz(d)·Tx(a)·Rx(α)` (docs/model.md §2).
//!
//! Frames are `IsometryMatrix3` (rotation matrix + translation) rather than quaternion
//! isometries: chaining ten DH links is then plain 3×3 arithmetic with no normalisation,
//! which keeps forward kinematics allocation-free and a few tens of nanoseconds long.

use nalgebra::{IsometryMatrix3, Matrix3, Rotation3, Translation3, Vector3};

/// Whether the joint variable of a link replaces θ (revolute) or d (prismatic).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    /// The variable is θ, rad.
    Revolute,
    /// The variable is d, m.
    Prismatic,
}

/// One row of a DH table. The field that the joint variable replaces (θ for a revolute
/// link, d for a prismatic one) is ignored by [`DhLink::transform`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DhLink {
    /// Which parameter the joint variable replaces.
    pub kind: JointKind,
    /// θ, rad: rotation about z_{i−1} (fixed for a prismatic link, whose sine and cosine
    /// [`DhLink::new`] caches like α's).
    pub theta: f64,
    /// d, m: offset along z_{i−1} (fixed for a revolute link).
    pub d: f64,
    /// a, m: offset along x_i.
    pub a: f64,
    /// α, rad: twist about x_i. Set it through [`DhLink::new`]: the sine and cosine are
    /// cached there, so a later change of this field does not reach [`DhLink::transform`].
    pub alpha: f64,
    sin_alpha: f64,
    cos_alpha: f64,
    // sin/cos of the fixed θ of a prismatic link, so FK calls sin_cos only for the
    // revolute joints.
    sin_theta: f64,
    cos_theta: f64,
    alpha_class: AlphaClass,
}

/// The leg's twists are all 0 or ±π/2; for those the rotation columns of `T·A` are
/// sign-permutations, computed exactly (cos(π/2) is then 0, not 6e-17) and with
/// fewer operations in the hot loop.
#[derive(Debug, Clone, Copy, PartialEq)]
enum AlphaClass {
    Zero,
    PlusHalfPi,
    MinusHalfPi,
    General,
}

impl DhLink {
    /// A link with its fixed parameters; sin α and cos α are cached because α never changes.
    pub fn new(kind: JointKind, theta: f64, d: f64, a: f64, alpha: f64) -> Self {
        let (sin_alpha, cos_alpha) = alpha.sin_cos();
        let (sin_theta, cos_theta) = theta.sin_cos();
        let alpha_class = if alpha == 0.0 {
            AlphaClass::Zero
        } else if alpha == std::f64::consts::FRAC_PI_2 {
            AlphaClass::PlusHalfPi
        } else if alpha == -std::f64::consts::FRAC_PI_2 {
            AlphaClass::MinusHalfPi
        } else {
            AlphaClass::General
        };
        Self {
            kind,
            theta,
            d,
            a,
            alpha,
            sin_alpha,
            cos_alpha,
            sin_theta,
            cos_theta,
            alpha_class,
        }
    }

    #[inline]
    /// (sin θ, cos θ, d) of the link at joint value `q` (rad or m): the three numbers
    /// [`DhLink::post_multiply_with`] takes.
    pub fn sin_cos_d(&self, q: f64) -> (f64, f64, f64) {
        match self.kind {
            JointKind::Revolute => {
                // musl's sincos (the `libm` crate): same values as std here, ~25% faster.
                let (s, c) = libm::sincos(q);
                (s, c, self.d)
            }
            JointKind::Prismatic => (self.sin_theta, self.cos_theta, q),
        }
    }

    /// `T·A_i(q)` without forming `A_i`: with R's columns r0, r1, r2 and
    /// u = cθ·r0 + sθ·r1, v = −sθ·r0 + cθ·r1, the product's rotation columns are
    /// (u, cα·v + sα·r2, −sα·v + cα·r2) and its translation is t + a·u + d·r2.
    /// This is the hot loop of FK: about half the arithmetic of a general product.
    #[inline]
    pub fn post_multiply(&self, t: &IsometryMatrix3<f64>, q: f64) -> IsometryMatrix3<f64> {
        self.post_multiply_with(t, self.sin_cos_d(q))
    }

    /// [`DhLink::post_multiply`] with (sin θ, cos θ, d) already evaluated, so a chain can
    /// do all its trigonometry first and then a tight, dependency-only product loop.
    #[inline]
    pub fn post_multiply_with(
        &self,
        t: &IsometryMatrix3<f64>,
        (st, ct, d): (f64, f64, f64),
    ) -> IsometryMatrix3<f64> {
        let r = t.rotation.matrix();
        let (r0, r1, r2) = (
            r.column(0).into_owned(),
            r.column(1).into_owned(),
            r.column(2).into_owned(),
        );
        let u = r0 * ct + r1 * st;
        let v = r1 * ct - r0 * st;
        let (c1, c2) = match self.alpha_class {
            AlphaClass::Zero => (v, r2),
            AlphaClass::PlusHalfPi => (r2, -v),
            AlphaClass::MinusHalfPi => (-r2, v),
            AlphaClass::General => {
                let (sa, ca) = (self.sin_alpha, self.cos_alpha);
                (v * ca + r2 * sa, r2 * ca - v * sa)
            }
        };
        let mut p = t.translation.vector + r2 * d;
        if self.a != 0.0 {
            p += u * self.a;
        }
        IsometryMatrix3::from_parts(
            Translation3::from(p),
            Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[u, c1, c2])),
        )
    }

    /// θ and d of this link for joint variable `q`.
    #[inline]
    pub fn theta_d(&self, q: f64) -> (f64, f64) {
        match self.kind {
            JointKind::Revolute => (q, self.d),
            JointKind::Prismatic => (self.theta, q),
        }
    }

    /// `A_i(q)`: the pose of frame i in frame i−1.
    #[inline]
    pub fn transform(&self, q: f64) -> IsometryMatrix3<f64> {
        let (st, ct, d) = self.sin_cos_d(q);
        let (sa, ca) = (self.sin_alpha, self.cos_alpha);
        let rotation = Matrix3::new(
            ct,
            -st * ca,
            st * sa, //
            st,
            ct * ca,
            -ct * sa, //
            0.0,
            sa,
            ca,
        );
        IsometryMatrix3::from_parts(
            Translation3::new(self.a * ct, self.a * st, d),
            Rotation3::from_matrix_unchecked(rotation),
        )
    }
}

/// Rotation about x by `angle`; a helper for tests and for the URDF's fixed offsets.
pub fn rot_x(angle: f64) -> Rotation3<f64> {
    Rotation3::from_axis_angle(&Vector3::x_axis(), angle)
}

/// Rotation about z by `angle`.
pub fn rot_z(angle: f64) -> Rotation3<f64> {
    Rotation3::from_axis_angle(&Vector3::z_axis(), angle)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    /// The product Rz(θ)·Tz(d)·Tx(a)·Rx(α) built from separate nalgebra factors.
    fn factored(theta: f64, d: f64, a: f64, alpha: f64) -> IsometryMatrix3<f64> {
        IsometryMatrix3::from_parts(Translation3::identity(), rot_z(theta))
            * IsometryMatrix3::from_parts(Translation3::new(0.0, 0.0, d), Rotation3::identity())
            * IsometryMatrix3::from_parts(Translation3::new(a, 0.0, 0.0), Rotation3::identity())
            * IsometryMatrix3::from_parts(Translation3::identity(), rot_x(alpha))
    }

    #[test]
    fn closed_form_equals_product_of_elementary_transforms() {
        let cases = [
            (JointKind::Revolute, 0.3, 0.12, 0.05, FRAC_PI_2, 0.7),
            (JointKind::Revolute, 0.0, 0.0, 0.2, -0.4, -2.1),
            (JointKind::Prismatic, -FRAC_PI_2, 0.0, 0.03, 1.1, 0.015),
        ];
        for (kind, theta, d, a, alpha, q) in cases {
            let link = DhLink::new(kind, theta, d, a, alpha);
            let (t, dd) = link.theta_d(q);
            let expected = factored(t, dd, a, alpha).to_homogeneous();
            let got = link.transform(q).to_homogeneous();
            assert!(
                (expected - got).abs().max() < 1e-15,
                "{kind:?}: {got} vs {expected}"
            );
        }
    }

    #[test]
    fn post_multiply_equals_the_general_product() {
        let t = IsometryMatrix3::from_parts(
            Translation3::new(0.1, -0.2, 0.3),
            Rotation3::from_euler_angles(0.3, -1.1, 2.0),
        );
        for (kind, theta, d, a, alpha, q) in [
            (JointKind::Revolute, 0.0, 0.45, 0.07, -FRAC_PI_2, 1.3),
            (JointKind::Prismatic, FRAC_PI_2, 0.0, 0.02, 0.4, -0.03),
            (JointKind::Revolute, 0.0, 0.0, 0.0, FRAC_PI_2, 0.7),
            (JointKind::Revolute, 0.0, 0.1, 0.0, 0.0, -0.7),
            (JointKind::Prismatic, -FRAC_PI_2, 0.0, 0.0, -FRAC_PI_2, 0.01),
        ] {
            let link = DhLink::new(kind, theta, d, a, alpha);
            let general = (t * link.transform(q)).to_homogeneous();
            let fast = link.post_multiply(&t, q).to_homogeneous();
            assert!((general - fast).abs().max() < 1e-15);
        }
    }

    #[test]
    fn revolute_variable_replaces_theta_and_prismatic_replaces_d() {
        let r = DhLink::new(JointKind::Revolute, 9.0, 0.5, 0.0, 0.0);
        assert_eq!(r.theta_d(0.25), (0.25, 0.5));
        let p = DhLink::new(JointKind::Prismatic, 0.75, 9.0, 0.0, 0.0);
        assert_eq!(p.theta_d(0.25), (0.75, 0.25));
    }
}
