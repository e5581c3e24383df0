//! Segment frames from tracked points and the Cardan (x-y-z) angles of the paper's eqs
//! 14–19, corrected as docs/model.md §6 states.

use nalgebra::{Matrix3, Vector3};

use super::MeasureError;

/// Below this (m), two points meant to span a bone axis are taken as coincident.
pub const MIN_AXIS_LENGTH: f64 = 1e-3;
/// An ML axis whose component orthogonal to the mechanical axis is below this fraction of
/// its length (sin ≈ 5.7°) is too close to parallel to define the segment's twist.
pub const MIN_ML_ORTHOGONALITY: f64 = 0.1;

/// `xyz(R)`: (a, b, c) with R = Rx(a)·Ry(b)·Rz(c) (the printed eqs 14 and 17 drop the
/// minus sign in a).
#[inline]
pub fn xyz(r: &Matrix3<f64>) -> (f64, f64, f64) {
    let a = (-r[(1, 2)]).atan2(r[(2, 2)]);
    // Entries of a rotation matrix: no overflow to guard against, so no `hypot`.
    let b = r[(0, 2)].atan2((r[(0, 0)] * r[(0, 0)] + r[(0, 1)] * r[(0, 1)]).sqrt());
    let c = (-r[(0, 1)]).atan2(r[(0, 0)]);
    (a, b, c)
}

/// The segment frame [x y z] with z along `proximal − distal` and x the ML axis made
/// orthogonal to it (docs/model.md §6, "Segment frames").
pub fn segment_frame(
    segment: &'static str,
    proximal: &Vector3<f64>,
    distal: &Vector3<f64>,
    ml_axis: &Vector3<f64>,
) -> Result<Matrix3<f64>, MeasureError> {
    let axis = proximal - distal;
    let length = axis.norm();
    if length.is_nan() || length < MIN_AXIS_LENGTH {
        return Err(MeasureError::Degenerate {
            segment,
            reason: format!("mechanical axis is {:.3} mm long", length * 1e3),
        });
    }
    let z = axis / length;
    let ml_norm = ml_axis.norm();
    if ml_norm.is_nan() || ml_norm <= 1e-12 {
        return Err(MeasureError::Degenerate {
            segment,
            reason: "medio-lateral axis has zero length".into(),
        });
    }
    let x_raw = ml_axis - z * ml_axis.dot(&z);
    let x_norm = x_raw.norm();
    if x_norm.is_nan() || x_norm < MIN_ML_ORTHOGONALITY * ml_norm {
        return Err(MeasureError::Degenerate {
            segment,
            reason: format!(
                "medio-lateral axis is within {:.1}° of the mechanical axis",
                (x_norm / ml_norm).asin().to_degrees()
            ),
        });
    }
    let x = x_raw / x_norm;
    let y = z.cross(&x);
    Ok(Matrix3::from_columns(&[x, y, z]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Rotation3;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn xyz_inverts_rx_ry_rz(a in -3.0f64..3.0, b in -1.5f64..1.5, c in -3.0f64..3.0) {
            let r = Rotation3::from_axis_angle(&Vector3::x_axis(), a)
                * Rotation3::from_axis_angle(&Vector3::y_axis(), b)
                * Rotation3::from_axis_angle(&Vector3::z_axis(), c);
            let (ga, gb, gc) = xyz(r.matrix());
            prop_assert!((ga - a).abs() < 1e-12 && (gb - b).abs() < 1e-12 && (gc - c).abs() < 1e-12);
        }
    }

    /// docs/model.md §6.2: eq. 13's half-turn about the bisector of the two segment
    /// vectors maps the femur onto the tibia and gets flexion and varus, but its axial
    /// angle is a spurious ≈180°, while the full frames carry the knee's real twist.
    #[test]
    fn half_turn_about_the_bisector_gets_flexion_and_varus_but_not_the_twist() {
        let (flexion, varus, twist) = (60f64.to_radians(), 5f64.to_radians(), 10f64.to_radians());
        let femur_from_tibia = Rotation3::from_axis_angle(&Vector3::x_axis(), -flexion)
            * Rotation3::from_axis_angle(&Vector3::y_axis(), varus)
            * Rotation3::from_axis_angle(&Vector3::z_axis(), twist);
        let v_f = Vector3::z();
        let v_t = femur_from_tibia * Vector3::z();
        let t = v_f + v_t;
        let half_turn = 2.0 * t * t.transpose() / t.dot(&t) - Matrix3::identity();
        assert!((half_turn * v_f - v_t).norm() < 1e-12);
        let (a, b, c) = xyz(&half_turn);
        assert!((a + flexion).abs() < 1e-12, "flexion {}", -a.to_degrees());
        assert!((b - varus).abs() < 1e-12, "varus {}", b.to_degrees());
        assert!(
            (c.abs() - std::f64::consts::PI).abs() < 5f64.to_radians(),
            "axial angle {}°",
            c.to_degrees()
        );
        let (_, _, frames_twist) = xyz(femur_from_tibia.matrix());
        assert!((frames_twist - twist).abs() < 1e-12);
    }

    #[test]
    fn straight_segment_frame_is_identity() {
        let f = segment_frame(
            "femur",
            &Vector3::zeros(),
            &Vector3::new(0.0, 0.0, -0.45),
            &Vector3::new(2.0, 0.0, 0.3),
        )
        .unwrap();
        assert!((f - Matrix3::identity()).abs().max() < 1e-15);
    }

    #[test]
    fn degenerate_geometry_is_refused() {
        let o = Vector3::zeros();
        let down = Vector3::new(0.0, 0.0, -0.4);
        assert!(segment_frame("femur", &o, &Vector3::new(0.0, 0.0, -1e-4), &Vector3::x()).is_err());
        assert!(segment_frame("femur", &o, &down, &Vector3::zeros()).is_err());
        let err = segment_frame("tibia", &o, &down, &Vector3::new(0.01, 0.0, 1.0)).unwrap_err();
        assert!(
            err.to_string().contains("tibia") && err.to_string().contains("mechanical axis"),
            "{err}"
        );
        assert!(segment_frame("tibia", &o, &down, &Vector3::new(f64::NAN, 0.0, 0.0)).is_err());
    }
}
