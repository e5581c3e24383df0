//! What the measurement needs to know of the patient besides the leg: the CT
//! calibration of the rigid bodies.

use nalgebra::{UnitQuaternion, Vector3};

/// CT calibration of the three rigid bodies; every point in its own body's frame (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CtLandmarks {
    /// Hip-joint center in the pelvis body's frame (m).
    pub hip_center: Vector3<f64>,
    /// W's axes expressed in the pelvis body's frame.
    pub pelvis_body_from_w: UnitQuaternion<f64>,
    /// Femoral condyle center (the knee point) in the femur body's frame (m).
    pub condyle_center: Vector3<f64>,
    /// Femoral medio-lateral axis, pointing lateral (unit).
    pub femur_ml_axis: Vector3<f64>,
    /// Top of the tibia in the tibia body's frame (m).
    pub tibia_top: Vector3<f64>,
    /// Ankle center (the foot point) in the tibia body's frame (m).
    pub ankle_center: Vector3<f64>,
    /// Tibial medio-lateral axis, pointing lateral (unit).
    pub tibia_ml_axis: Vector3<f64>,
}
