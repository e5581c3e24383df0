//! The ground-truth leg, built from elementary rotations (docs/model.md §1, the
//! simulator's brief), deliberately without the DH model so a simulated
//! session checks the model instead of echoing it. Trigonometry goes through `libm` so
//! seeded sessions are bit-identical across platforms.

use nalgebra::{Matrix3, Rotation3, Vector3};

/// The rotation by `a` (rad) about x.
pub fn rx(a: f64) -> Rotation3<f64> {
    let (s, c) = libm::sincos(a);
    Rotation3::from_matrix_unchecked(Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c))
}

/// The rotation by `a` (rad) about y.
pub fn ry(a: f64) -> Rotation3<f64> {
    let (s, c) = libm::sincos(a);
    Rotation3::from_matrix_unchecked(Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c))
}

/// The rotation by `a` (rad) about z.
pub fn rz(a: f64) -> Rotation3<f64> {
    let (s, c) = libm::sincos(a);
    Rotation3::from_matrix_unchecked(Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0))
}

/// The rotation by |v| about v (Rodrigues).
pub fn axis_angle(v: &Vector3<f64>) -> Rotation3<f64> {
    let angle = v.norm();
    if angle < 1e-300 {
        return Rotation3::identity();
    }
    let k = v / angle;
    let (s, c) = libm::sincos(angle);
    let kx = k.cross_matrix();
    Rotation3::from_matrix_unchecked(Matrix3::identity() + kx * s + kx * kx * (1.0 - c))
}

/// The leg in the model frame W (hip center at the origin; right leg: x lateral,
/// y anterior, z superior).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegPose {
    /// Femur segment axes in W (origin at the hip center).
    pub femur: Rotation3<f64>,
    /// Condyle center K.
    pub knee: Vector3<f64>,
    /// Tibia segment axes in W (origin at the tibia top).
    pub tibia: Rotation3<f64>,
    /// Tibia top P.
    pub tibia_top: Vector3<f64>,
    /// Ankle center F.
    pub foot: Vector3<f64>,
}

/// A right leg at anatomical joint values `q` (canonical order) with femur length `l4`
/// and tibia length `l10`:
/// `R_femur = Rx(flexion)·Ry(adduction)·Rz(internal rotation)`, `K = R_femur·(0, 0, −L4)`;
/// `R_tibia = R_femur·Rx(−knee flexion)·Ry(varus)·Rz(knee internal rotation)`; the tibia
/// top P is K moved by the sliding along the flexed tibia's anterior axis, then the
/// medial translation along its −x and the distraction along its −z after varus; the
/// foot is `P + R_tibia·(0, 0, −L10)`. Body align shifts everything along +z.
pub fn leg_pose(q: &[f64; 10], l4: f64, l10: f64) -> LegPose {
    let [align, hip_flex, hip_add, hip_rot, knee_flex, sliding, varus, medial, gap, knee_rot] = *q;
    let origin = Vector3::new(0.0, 0.0, align);
    let femur = rx(hip_flex) * ry(hip_add) * rz(hip_rot);
    let knee = origin + femur * Vector3::new(0.0, 0.0, -l4);
    let flexed = femur * rx(-knee_flex);
    let tilted = flexed * ry(varus);
    let tibia = tilted * rz(knee_rot);
    let tibia_top =
        knee + flexed * Vector3::new(0.0, sliding, 0.0) + tilted * Vector3::new(-medial, 0.0, -gap);
    let foot = tibia_top + tibia * Vector3::new(0.0, 0.0, -l10);
    LegPose {
        femur,
        knee,
        tibia,
        tibia_top,
        foot,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn senses_follow_the_spec() {
        let (l4, l10) = (0.453, 0.372);
        let straight = leg_pose(&[0.0; 10], l4, l10);
        assert!((straight.foot - Vector3::new(0.0, 0.0, -(l4 + l10))).norm() < 1e-15);
        let mut q = [0.0; 10];
        q[1] = 0.3; // hip flexion: knee anterior
        assert!(leg_pose(&q, l4, l10).knee.y > 0.1);
        let mut q = [0.0; 10];
        q[2] = 0.3; // adduction: knee medial (−x on the right leg)
        assert!(leg_pose(&q, l4, l10).knee.x < -0.1);
        let mut q = [0.0; 10];
        q[4] = 1.0; // knee flexion: foot posterior
        assert!(leg_pose(&q, l4, l10).foot.y < -0.2);
        q[5] = 0.01; // sliding: tibia top anterior of the flexed tibia
        let p = leg_pose(&q, l4, l10);
        let anterior = p.femur * rx(-1.0) * Vector3::y();
        assert!(((p.tibia_top - p.knee).dot(&anterior) - 0.01).abs() < 1e-15);
        let mut q = [0.0; 10];
        q[6] = 0.1; // varus: foot medial
        assert!(leg_pose(&q, l4, l10).foot.x < -0.03);
        assert!(
            (axis_angle(&Vector3::new(0.0, 0.0, 0.4)).matrix() - rz(0.4).matrix()).norm() < 1e-15
        );
    }
}
