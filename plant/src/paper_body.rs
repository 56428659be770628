//! The paper's arm's body: fixed-step RK4 on eq. (7), M(q) q'' + C(q, q') q' + B q' + g(q) = tau.

use hil_common::arm::ArmModel;
use nalgebra::Vector2;

/// Joint positions and velocities of the arm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmState {
    pub q_rad: Vector2<f64>,
    pub dq_rad_s: Vector2<f64>,
}

impl ArmState {
    /// At rest, hanging (q = 0 is the stable equilibrium of g(q)).
    pub const REST: ArmState = ArmState { q_rad: Vector2::new(0.0, 0.0), dq_rad_s: Vector2::new(0.0, 0.0) };

    pub fn is_finite(&self) -> bool {
        self.q_rad.iter().chain(self.dq_rad_s.iter()).all(|x| x.is_finite())
    }
}

fn accel(model: &ArmModel<f64>, q: &Vector2<f64>, dq: &Vector2<f64>, tau: &Vector2<f64>) -> Vector2<f64> {
    model.forward_dynamics(q, dq, tau).unwrap_or(Vector2::new(f64::NAN, f64::NAN))
}

/// One RK4 step of length `dt_s` with the torque `tau_nm` held constant.
pub fn rk4_step(model: &ArmModel<f64>, x: &ArmState, tau_nm: &Vector2<f64>, dt_s: f64) -> ArmState {
    rk4_step_from(model, x, tau_nm, dt_s, accel(model, &x.q_rad, &x.dq_rad_s, tau_nm))
}

/// [`rk4_step`] given the first stage's acceleration `a1` = q''(x, tau) (the friction
/// solve has already computed what it needs).
pub fn rk4_step_from(
    model: &ArmModel<f64>,
    x: &ArmState,
    tau_nm: &Vector2<f64>,
    dt_s: f64,
    a1: Vector2<f64>,
) -> ArmState {
    let (q, v) = (x.q_rad, x.dq_rad_s);
    let (q2, v2) = (q + v * (dt_s / 2.0), v + a1 * (dt_s / 2.0));
    let a2 = accel(model, &q2, &v2, tau_nm);
    let (q3, v3) = (q + v2 * (dt_s / 2.0), v + a2 * (dt_s / 2.0));
    let a3 = accel(model, &q3, &v3, tau_nm);
    let (q4, v4) = (q + v3 * dt_s, v + a3 * dt_s);
    let a4 = accel(model, &q4, &v4, tau_nm);
    ArmState {
        q_rad: q + (v + v2 * 2.0 + v3 * 2.0 + v4) * (dt_s / 6.0),
        dq_rad_s: v + (a1 + a2 * 2.0 + a3 * 2.0 + a4) * (dt_s / 6.0),
    }
}

/// Total mechanical energy (1/2 q'^T M q' + U), for conservation checks.
pub fn energy(model: &ArmModel<f64>, x: &ArmState) -> f64 {
    0.5 * (x.dq_rad_s.transpose() * model.inertia(&x.q_rad) * x.dq_rad_s)[0] + model.potential(&x.q_rad)
}

#[cfg(test)]
mod tests {
    use super::*;
    use hil_common::arm::ArmParams;

    #[test]
    fn energy_is_conserved_without_friction_and_torque() {
        let p = ArmParams { b1_nms: 0.0, b2_nms: 0.0, ..ArmParams::PAPER };
        let m = ArmModel::new(&p);
        let mut x = ArmState { q_rad: Vector2::new(1.0, -0.5), dq_rad_s: Vector2::new(2.0, -3.0) };
        let e0 = energy(&m, &x);
        for _ in 0..40_000 {
            x = rk4_step(&m, &x, &Vector2::zeros(), 2.5e-4);
        }
        let e1 = energy(&m, &x);
        assert!((e1 - e0).abs() < 1e-6 * e0.abs(), "{e0} -> {e1}");
    }

    #[test]
    fn viscous_friction_dissipates() {
        let m = ArmModel::new(&ArmParams::PAPER);
        let mut x = ArmState { q_rad: Vector2::new(1.0, -0.5), dq_rad_s: Vector2::new(2.0, -3.0) };
        let e0 = energy(&m, &x);
        for _ in 0..4000 {
            x = rk4_step(&m, &x, &Vector2::zeros(), 2.5e-4);
        }
        assert!(energy(&m, &x) < e0 - 1.0);
    }
}
