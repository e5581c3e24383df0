//! A tracked rigid-body pose, validated once at the edge so the pipeline can trust it.

use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};

use super::MeasureError;

/// Quaternions whose norm is further than this from 1 are refused, not normalised: a
/// tracker does not produce them, so they signal a broken message.
pub const QUATERNION_TOLERANCE: f64 = 1e-3;

/// Pose of a rigid body in the tracking frame, rotation as a matrix for the arithmetic.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidPose {
    /// Orientation of the body in the tracking frame (proper rotation matrix).
    pub rotation: Matrix3<f64>,
    /// Position of the body's origin in the tracking frame (m).
    pub position: Vector3<f64>,
}

impl RigidPose {
    /// From a position and an `[x, y, z, w]` quaternion, as in `geometry_msgs/Pose`.
    pub fn from_parts(
        body: &'static str,
        position: [f64; 3],
        orientation: [f64; 4],
    ) -> Result<Self, MeasureError> {
        if !position.iter().all(|v| v.is_finite()) {
            return Err(MeasureError::NotFinite {
                body,
                field: "position",
            });
        }
        if !orientation.iter().all(|v| v.is_finite()) {
            return Err(MeasureError::NotFinite {
                body,
                field: "orientation",
            });
        }
        let [x, y, z, w] = orientation;
        let q = Quaternion::new(w, x, y, z);
        let norm = q.norm();
        if (norm - 1.0).abs() > QUATERNION_TOLERANCE {
            return Err(MeasureError::NonUnitQuaternion {
                body,
                norm,
                tolerance: QUATERNION_TOLERANCE,
            });
        }
        Ok(Self {
            rotation: UnitQuaternion::from_quaternion(q)
                .to_rotation_matrix()
                .into_inner(),
            position: Vector3::from(position),
        })
    }

    /// A point given in the body's frame, expressed in the tracking frame.
    #[inline]
    pub fn point(&self, local: &Vector3<f64>) -> Vector3<f64> {
        self.rotation * local + self.position
    }

    /// A direction given in the body's frame, expressed in the tracking frame.
    #[inline]
    pub fn direction(&self, local: &Vector3<f64>) -> Vector3<f64> {
        self.rotation * local
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refuses_nan_and_non_unit_quaternions_naming_the_body() {
        let e =
            RigidPose::from_parts("femur", [0.0, f64::NAN, 0.0], [0.0, 0.0, 0.0, 1.0]).unwrap_err();
        assert_eq!(e.to_string(), "femur: position is not finite");
        let e = RigidPose::from_parts("tibia", [0.0; 3], [0.0, 0.0, 0.0, 1.1]).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("tibia: orientation quaternion has norm 1.1"),
            "{e}"
        );
        let e = RigidPose::from_parts("pelvis", [0.0; 3], [0.0; 4]).unwrap_err();
        assert!(matches!(e, MeasureError::NonUnitQuaternion { .. }));
        assert!(RigidPose::from_parts("pelvis", [0.0; 3], [0.0, 0.0, 0.0, 1.0005]).is_ok());
    }
}
