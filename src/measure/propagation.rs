//! The covariance of one sample's coupled foot error, to first order, from what is known of
//! its inputs: the three bodies' pose noise (their markers, [`MarkerBody`]), the CT
//! landmarks' and medio-lateral axes' errors, the hip center's, and the knee curves' at the
//! sample's flexion.
//!
//! The coupled foot error depends on the inputs only through five quantities in W: the
//! measured knee, tibia top and foot, and the two medio-lateral directions (15 numbers).
//! Its Jacobian with respect to them is taken by central differences of the model's side of
//! the measurement (`Measurer::model_side`); how each input moves the 15 numbers is
//! linear and written out below. The sources are independent; each body's centroid and
//! rotation errors are uncorrelated ([`MarkerBody`]); the error of W's own rotation is
//! carried into every point and direction, and left out of the final turn into the
//! tracking frame (second order). Allocation-free.

use nalgebra::{Matrix3, SMatrix, Vector3};

use super::markers::MarkerBody;
use super::pipeline::Measurer;
use super::{MeasureError, RigidPose};

/// What is known of one sample's inputs.
#[derive(Debug, Clone)]
pub struct InputNoise {
    /// The pelvis, femur and tibia bodies' markers.
    pub bodies: [MarkerBody; 3],
    /// The per-axis standard deviation of one marker (m).
    pub marker_sigma: f64,
    /// The per-axis standard deviation of a CT landmark point (m).
    pub landmark_sigma: f64,
    /// The angular standard deviation of a medio-lateral axis, about each axis across it
    /// (rad).
    pub axis_sigma: f64,
    /// The hip center's own per-axis standard deviation, pelvis body frame (m), beside
    /// `landmark_sigma`.
    pub hip_center_sigma: Vector3<f64>,
    /// The knee curves' standard deviation at the sample's flexion: sliding, medial, gap
    /// (m).
    pub curve_sigma: [f64; 3],
}

/// Step (m, and unit-free for directions) of the central differences: small beside the
/// leg, large beside rounding (the foot is computed to about 1e-16 m relative).
const STEP: f64 = 1e-6;

impl Measurer {
    /// The covariance (m², tracking frame) of the sample's `foot_error_coupled`.
    pub fn foot_error_covariance(
        &self,
        poses: [&RigidPose; 3],
        noise: &InputNoise,
    ) -> Result<Matrix3<f64>, MeasureError> {
        let [pelvis, femur, tibia] = poses;
        let c = self.calibration();
        let tracking_from_w = self.tracking_from_w(pelvis);
        let r_w = *tracking_from_w.rotation.matrix();
        let hip = tracking_from_w.translation.vector;
        // The five quantities in the tracking frame, and in W.
        let knee = femur.point(&c.condyle_center);
        let top = tibia.point(&c.tibia_top);
        let foot = tibia.point(&c.ankle_center);
        let ml_f = femur.direction(&c.femur_ml_axis);
        let ml_t = tibia.direction(&c.tibia_ml_axis);
        let points = [knee, top, foot];
        let w = |p: &Vector3<f64>| r_w.transpose() * (p - hip);
        let x0 = [
            w(&knee),
            w(&top),
            w(&foot),
            r_w.transpose() * ml_f,
            r_w.transpose() * ml_t,
        ];

        // The Jacobian of the coupled error in W, e = foot_coupled − foot, by quantity.
        let error = |x: &[Vector3<f64>; 5]| -> Result<Vector3<f64>, MeasureError> {
            let m = self.model_side(&x[0], &x[1], &x[2], &x[3], &x[4])?;
            Ok(m.foot_coupled - x[2])
        };
        let mut jac: SMatrix<f64, 3, 15> = SMatrix::zeros();
        for i in 0..15 {
            let (q, k) = (i / 3, i % 3);
            let (mut up, mut down) = (x0, x0);
            up[q][k] += STEP;
            down[q][k] -= STEP;
            let col = (error(&up)? - error(&down)?) / (2.0 * STEP);
            jac.set_column(i, &col);
        }
        let block = |q: usize| -> Matrix3<f64> { jac.fixed_view::<3, 3>(0, 3 * q).into_owned() };
        let j = [block(0), block(1), block(2), block(3), block(4)];

        // Each source as a 3×3 map into the error (W), with its covariance.
        let mut cov = Matrix3::zeros();
        let mut add = |map: Matrix3<f64>, source: Matrix3<f64>| {
            cov += map * source * map.transpose();
        };
        let rt = r_w.transpose();
        let s2 = noise.marker_sigma * noise.marker_sigma;
        let l2 = noise.landmark_sigma * noise.landmark_sigma;
        let [pb, fb, tb] = &noise.bodies;

        // The pelvis: its centroid and the hip landmark move W's origin (every point by
        // −δH); its rotation also turns W.
        let shift = -(j[0] + j[1] + j[2]) * rt;
        add(shift, Matrix3::identity() * (s2 / pb.count() as f64));
        let hip_lever = (pelvis.rotation * (c.hip_center - pb.centroid())).cross_matrix();
        let turn_points: Matrix3<f64> = (0..3)
            .map(|q| j[q] * rt * (points[q] - hip).cross_matrix())
            .sum();
        let turn_dirs = j[3] * rt * ml_f.cross_matrix() + j[4] * rt * ml_t.cross_matrix();
        let pelvis_turn = shift * -hip_lever + turn_points + turn_dirs;
        let r_p = pelvis.rotation;
        add(
            pelvis_turn,
            r_p * pb.rotation_covariance(noise.marker_sigma) * r_p.transpose(),
        );
        let hip_cov = Matrix3::from_diagonal(
            &noise
                .hip_center_sigma
                .component_mul(&noise.hip_center_sigma),
        ) + Matrix3::identity() * l2;
        add(shift * r_p, hip_cov);

        // The femur: the knee and its axis.
        let r_f = femur.rotation;
        add(j[0] * rt, Matrix3::identity() * (s2 / fb.count() as f64));
        let knee_lever = (r_f * (c.condyle_center - fb.centroid())).cross_matrix();
        let femur_turn = -(j[0] * rt * knee_lever) - j[3] * rt * ml_f.cross_matrix();
        add(
            femur_turn,
            r_f * fb.rotation_covariance(noise.marker_sigma) * r_f.transpose(),
        );
        add(j[0] * rt * r_f, Matrix3::identity() * l2);
        add(j[3] * rt * r_f, across(&c.femur_ml_axis, noise.axis_sigma));

        // The tibia: its top, the ankle and its axis.
        let r_t = tibia.rotation;
        add(
            (j[1] + j[2]) * rt,
            Matrix3::identity() * (s2 / tb.count() as f64),
        );
        let top_lever = (r_t * (c.tibia_top - tb.centroid())).cross_matrix();
        let foot_lever = (r_t * (c.ankle_center - tb.centroid())).cross_matrix();
        let tibia_turn =
            -(j[1] * rt * top_lever) - j[2] * rt * foot_lever - j[4] * rt * ml_t.cross_matrix();
        add(
            tibia_turn,
            r_t * tb.rotation_covariance(noise.marker_sigma) * r_t.transpose(),
        );
        add(j[1] * rt * r_t, Matrix3::identity() * l2);
        add(j[2] * rt * r_t, Matrix3::identity() * l2);
        add(j[4] * rt * r_t, across(&c.tibia_ml_axis, noise.axis_sigma));

        // The knee curves at this flexion move the coupled foot along z5, z7, z8.
        let m = self.model_side(&x0[0], &x0[1], &x0[2], &x0[3], &x0[4])?;
        let curves = Vector3::from(noise.curve_sigma);
        add(
            m.axes,
            Matrix3::from_diagonal(&curves.component_mul(&curves)),
        );

        Ok(r_w * cov * r_w.transpose())
    }
}

/// The covariance of a direction `v` turned by a small random angle of standard deviation
/// `sigma` about each axis across it: `σ²(‖v‖² I − v vᵀ)`.
fn across(v: &Vector3<f64>, sigma: f64) -> Matrix3<f64> {
    (Matrix3::identity() * v.norm_squared() - v * v.transpose()) * (sigma * sigma)
}
