//! The paper's bound on the model foot error (docs/model.md §8, eqs 5–12).
//!
//! `R_e = Rx(φ/√3)·Ry(φ/√3)·Rz(φ/√3)`, `k_fo = (R_e − I)·v_f`, `τ1 = ‖k_fo‖ + ‖k_c‖`,
//! `τ2 = ‖k_s + k_xz + k_c‖ + ‖(R_e − I)·v_t‖`, `e_max = τ1 + τ2 − k_ts,max`.
//! We compute the collinear case the defaults assume: k_s (= k_ts,max), k_xz and
//! k_c along one line, so ‖k_t‖ is the sum of their lengths and subtracting the scalar
//! k_ts,max is exact. v_f and v_t are the femur and tibia along the straight leg
//! (0, 0, −L): the bound is one number per patient, as the paper reports it.

use nalgebra::{Matrix3, Rotation3, Vector3};

/// Inputs of the paper's uncertainty bound (docs/model.md §8), SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UncertaintyInputs {
    /// φ: angular error of the mechanical axes (rad).
    pub phi: f64,
    /// k_c: CT point error (m).
    pub k_c: f64,
    /// k_xz: knee x–z translation error (m).
    pub k_xz: f64,
    /// k_ts,max: maximum tibial sliding (m).
    pub k_ts_max: f64,
}

/// The paper's bound on the model foot error and its two terms (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UncertaintyBound {
    /// τ1: the hip error seen at the knee (m).
    pub tau1: f64,
    /// τ2: the knee error seen at the foot (m).
    pub tau2: f64,
    /// e_max = τ1 + τ2 − k_ts,max: the maximum foot error (m).
    pub e_max: f64,
}

/// `R_e − I` for an angular error φ shared equally by the three axes.
pub fn rotation_error(phi: f64) -> Matrix3<f64> {
    let s = phi / 3f64.sqrt();
    let r = Rotation3::from_axis_angle(&Vector3::x_axis(), s)
        * Rotation3::from_axis_angle(&Vector3::y_axis(), s)
        * Rotation3::from_axis_angle(&Vector3::z_axis(), s);
    r.matrix() - Matrix3::identity()
}

/// τ1, τ2 and e_max for femur length `l_f` and tibia length `l_t` (m).
pub fn bound(inputs: &UncertaintyInputs, l_f: f64, l_t: f64) -> UncertaintyBound {
    let re = rotation_error(inputs.phi);
    let k_fo = re * Vector3::new(0.0, 0.0, -l_f);
    let k_to = re * Vector3::new(0.0, 0.0, -l_t);
    let tau1 = k_fo.norm() + inputs.k_c;
    let k_t = inputs.k_ts_max + inputs.k_xz + inputs.k_c;
    let tau2 = k_t + k_to.norm();
    UncertaintyBound {
        tau1,
        tau2,
        e_max: tau1 + tau2 - inputs.k_ts_max,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_papers_inputs_reproduce_the_papers_figures() {
        // The paper's inputs: φ = 0.2°, k_c = 0.3 mm, k_xz = 0.56 mm, k_ts,max = 21 mm,
        // L4 = 453 mm, L10 = 372 mm.
        let inputs = UncertaintyInputs {
            phi: 0.2f64.to_radians(),
            k_c: 0.0003,
            k_xz: 0.00056,
            k_ts_max: 0.021,
        };
        let b = bound(&inputs, 0.453, 0.372);
        // The paper prints mm to two decimals.
        assert!((b.tau1 * 1e3 - 1.59).abs() < 0.005, "tau1 {}", b.tau1 * 1e3);
        assert!(
            (b.tau2 * 1e3 - 22.92).abs() < 0.005,
            "tau2 {}",
            b.tau2 * 1e3
        );
        assert!(
            (b.e_max * 1e3 - 3.51).abs() < 0.005,
            "e_max {}",
            b.e_max * 1e3
        );
    }

    #[test]
    fn rotation_error_of_a_small_angle_moves_a_vector_by_phi_times_its_normal_part() {
        // A rotation by φ about (1,1,1)/√3 to first order: |(R−I)v| ≈ φ·|v|·sin(angle to axis).
        let phi = 1e-4;
        let v = Vector3::new(0.0, 0.0, -1.0);
        let moved = (rotation_error(phi) * v).norm();
        let expected = phi * (2.0f64 / 3.0).sqrt();
        assert!((moved - expected).abs() < 1e-9);
    }
}
