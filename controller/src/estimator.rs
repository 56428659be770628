//! Joint velocity from encoder positions.

use hil_common::joints::Joints;
use nalgebra::RealField;

/// Backward difference q'_k = (q_k - q_j) / ((k - j) h) over the last sample j taken
/// (section 4.5: the paper's experiments estimated velocity this way), joint by joint in
/// arithmetic `T`. Before the first difference the arm is taken to be at rest, as the
/// board starts.
#[derive(Debug, Clone, Copy, Default)]
pub struct BackwardDifference<T: RealField + Copy + Default> {
    last: Option<(u32, Joints<T>)>,
}

impl<T: RealField + Copy + Default> BackwardDifference<T> {
    pub fn new() -> Self {
        BackwardDifference { last: None }
    }

    /// The velocity at tick `tick` given its position; `h_s` the sampling period.
    pub fn update(&mut self, tick: u32, q: Joints<T>, h_s: T) -> Joints<T> {
        let dq = match self.last {
            Some((j, qj)) if tick > j => {
                let dt = h_s * nalgebra::convert::<f64, T>(f64::from(tick - j));
                q.zip_map(&qj, |a, b| (a - b) / dt)
            }
            _ => q.map(|_| T::zero()),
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
        assert_eq!(d.update(0, [0.0, 0.0].into(), 0.0025), [0.0, 0.0]);
        let near = |v: Joints<f64>, w: [f64; 2]| (0..2).all(|i| (v[i] - w[i]).abs() < 1e-12);
        assert!(near(d.update(1, [0.005, -0.01].into(), 0.0025), [2.0, -4.0]));
        assert!(near(d.update(4, [0.02, -0.04].into(), 0.0025), [2.0, -4.0])); // ticks 2, 3 lost
    }
}
