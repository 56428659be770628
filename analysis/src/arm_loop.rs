//! The bench's controller around the linearised arm, as a [`Loop`].
//!
//! Backward difference (the bench's default): the plant state is x = [dv, iota] with
//! iota = int dv dt since the last sample (reset at each sample), so that the velocity
//! estimate q'_k = (q_k - q_k-1) / h is iota_k / h, the mean over the last period. The
//! integral state z integrates by forward Euler, z_k+1 = z_k + h e_k (the torque at tick
//! k uses the errors up to k-1), and e = -dv_meas in deviations:
//!
//!   u_k = K_dq iota_k / h + K_z z_k,   z_k+1 = z_k - iota_k.
//!
//! Exact velocity: x = [dv], u_k = K_dq dv_k + K_z z_k, z_k+1 = z_k - h dv_k.

use crate::linear::VelocityLoop;
use crate::sampled::Loop;
use hil_common::scenario::VelocitySource;
use nalgebra::{DMatrix, Matrix2};

fn dm(m: &Matrix2<f64>) -> DMatrix<f64> {
    DMatrix::from_iterator(2, 2, m.iter().copied())
}

/// The sampled loop of `v` with the controller's velocity source and period h.
pub fn arm_loop(v: &VelocityLoop, velocity: VelocitySource, h_s: f64) -> Loop {
    let i2 = DMatrix::<f64>::identity(2, 2);
    match velocity {
        VelocitySource::BackwardDifference => {
            let mut a = DMatrix::zeros(4, 4);
            a.view_mut((0, 0), (2, 2)).copy_from(&dm(&v.a_v));
            a.view_mut((2, 0), (2, 2)).copy_from(&i2);
            let mut b = DMatrix::zeros(4, 2);
            b.view_mut((0, 0), (2, 2)).copy_from(&dm(&v.b_v));
            let reset = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![1.0, 1.0, 0.0, 0.0]));
            let mut bc = DMatrix::zeros(2, 4);
            bc.view_mut((0, 2), (2, 2)).copy_from(&(-&i2));
            let mut dc = DMatrix::zeros(2, 4);
            dc.view_mut((0, 2), (2, 2)).copy_from(&(dm(&v.k_dq) / h_s));
            Loop { a, b, reset, ac: i2.clone(), bc, cc: dm(&v.k_z), dc, h_s, hold_h: Default::default() }
        }
        VelocitySource::Exact => Loop {
            a: dm(&v.a_v),
            b: dm(&v.b_v),
            reset: i2.clone(),
            ac: i2.clone(),
            bc: -&i2 * h_s,
            cc: dm(&v.k_z),
            dc: dm(&v.k_dq),
            h_s,
            hold_h: Default::default(),
        },
    }
}

/// The rows of x that hold the velocity deviation dv.
pub const VELOCITY_ROWS: std::ops::Range<usize> = 0..2;

/// The rows of the controller's input y = x that carry the measured position (iota
/// with backward difference; none with exact velocity).
pub fn position_rows(velocity: VelocitySource) -> Option<std::ops::Range<usize>> {
    (velocity == VelocitySource::BackwardDifference).then_some(2..4)
}
