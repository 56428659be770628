//! The bench's controller around the linearised arm, as a [`Loop`], for n joints.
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
use nalgebra::{DMatrix, DVector};

/// The sampled loop of `v` with the controller's velocity source and period h.
pub fn arm_loop(v: &VelocityLoop, velocity: VelocitySource, h_s: f64) -> Loop {
    let n = v.joints();
    let eye = DMatrix::<f64>::identity(n, n);
    match velocity {
        VelocitySource::BackwardDifference => {
            let mut a = DMatrix::zeros(2 * n, 2 * n);
            a.view_mut((0, 0), (n, n)).copy_from(&v.a_v);
            a.view_mut((n, 0), (n, n)).copy_from(&eye);
            let mut b = DMatrix::zeros(2 * n, n);
            b.view_mut((0, 0), (n, n)).copy_from(&v.b_v);
            let reset = DMatrix::from_diagonal(&DVector::from_fn(2 * n, |i, _| f64::from(u8::from(i < n))));
            let mut bc = DMatrix::zeros(n, 2 * n);
            bc.view_mut((0, n), (n, n)).copy_from(&(-&eye));
            let mut dc = DMatrix::zeros(n, 2 * n);
            dc.view_mut((0, n), (n, n)).copy_from(&(&v.k_dq / h_s));
            Loop { a, b, reset, ac: eye.clone(), bc, cc: v.k_z.clone(), dc, h_s, hold_h: Default::default() }
        }
        VelocitySource::Exact => Loop {
            a: v.a_v.clone(),
            b: v.b_v.clone(),
            reset: eye.clone(),
            ac: eye.clone(),
            bc: -&eye * h_s,
            cc: v.k_z.clone(),
            dc: v.k_dq.clone(),
            h_s,
            hold_h: Default::default(),
        },
    }
}

/// The rows of x that hold the velocity deviation dv, for n joints.
pub fn velocity_rows(n: usize) -> std::ops::Range<usize> {
    0..n
}

/// The rows of the controller's input y = x that carry the measured position (iota
/// with backward difference; none with exact velocity), for n joints.
pub fn position_rows(velocity: VelocitySource, n: usize) -> Option<std::ops::Range<usize>> {
    (velocity == VelocitySource::BackwardDifference).then_some(n..2 * n)
}
