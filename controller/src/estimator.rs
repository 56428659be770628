//! Joint velocity from encoder positions.

use hil_common::joints::Joints;
use nalgebra::{RealField, Vector2};

/// Backward difference q'_k = (q_k - q_j) / ((k - j) h) over the last sample j taken
/// (section 4.5: the paper's experiments estimated velocity this way). Before the first
/// difference the arm is taken to be at rest, as the board starts.
#[derive(Debug, Clone, Copy, Default)]
pub struct BackwardDifference<T: RealField + Copy> {
    last: Option<(u32, Vector2<T>)>,
}

impl<T: RealField + Copy> BackwardDifference<T> {
    pub fn new() -> Self {
        BackwardDifference { last: None }
    }

    /// The velocity at tick `tick` given its position; `h_s` the sampling period.
    pub fn update(&mut self, tick: u32, q: Vector2<T>, h_s: T) -> Vector2<T> {
        let dq = match self.last {
            Some((j, qj)) if tick > j => (q - qj) / (h_s * nalgebra::convert::<f64, T>(f64::from(tick - j))),
            _ => Vector2::zeros(),
        };
        self.last = Some((tick, q));
        dq
    }
}

/// [`BackwardDifference`] for n joints in f64 (the same arithmetic, joint by joint).
#[derive(Debug, Clone, Copy, Default)]
pub struct JointsDifference {
    last: Option<(u32, Joints<f64>)>,
}

impl JointsDifference {
    pub fn new() -> Self {
        JointsDifference { last: None }
    }

    /// The velocity at tick `tick` given its position; `h_s` the sampling period.
    pub fn update(&mut self, tick: u32, q: Joints<f64>, h_s: f64) -> Joints<f64> {
        let dq = match self.last {
            Some((j, qj)) if tick > j => q.zip_map(&qj, |a, b| (a - b) / (h_s * f64::from(tick - j))),
            _ => q.map(|_| 0.0),
        };
        self.last = Some((tick, q));
        dq
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn differentiates_a_ramp_exactly_across_a_gap() {
        let mut d = BackwardDifference::<f64>::new();
        assert_eq!(d.update(0, Vector2::new(0.0, 0.0), 0.0025), Vector2::zeros());
        let v = d.update(1, Vector2::new(0.005, -0.01), 0.0025);
        assert!((v - Vector2::new(2.0, -4.0)).norm() < 1e-12);
        let v = d.update(4, Vector2::new(0.02, -0.04), 0.0025); // ticks 2, 3 lost
        assert!((v - Vector2::new(2.0, -4.0)).norm() < 1e-12);
    }
}
