//! Incremental encoders read as a counter board would: integer counts of q.

use hil_common::joints::Joints;
use std::f64::consts::TAU;

/// Counts per revolution per joint; `None` = ideal (unquantized) sensing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Encoder {
    pub counts_per_rev: Option<Joints<i64>>,
}

/// The whole edges a counter of `counts_per_rev` has counted at angle q (floor).
fn edges(q_rad: f64, counts_per_rev: i64) -> f64 {
    (q_rad * counts_per_rev as f64 / TAU).floor()
}

impl Encoder {
    /// Whether a 32-bit counter holds the counts of angle q (2^31 counts: about +-13 177
    /// rad with the paper's 1 024 000 counts per revolution); past it a counter would saturate or
    /// wrap, and the controller would read a wrong angle and a zero velocity.
    pub fn holds(&self, q_rad: &[f64]) -> bool {
        match self.counts_per_rev {
            None => true,
            Some(n) => q_rad
                .iter()
                .zip(n.iter())
                .all(|(q, n)| (f64::from(i32::MIN)..=f64::from(i32::MAX)).contains(&edges(*q, *n))),
        }
    }

    /// The counter value for angle q (floor: a counter counts whole edges); all 0 without
    /// an encoder (the sample then carries the exact state).
    pub fn read(&self, q_rad: &Joints<f64>) -> Joints<i32> {
        match self.counts_per_rev {
            None => q_rad.map(|_| 0),
            Some(n) => q_rad.zip_map(&n, |q, n| edges(q, n).clamp(i32::MIN as f64, i32::MAX as f64) as i32),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hil_common::wire::counts_to_rad;

    #[test]
    fn a_32_bit_counter_holds_about_13177_rad() {
        let e = Encoder { counts_per_rev: Some([1_024_000, 655_360].into()) };
        assert!(e.holds(&[13_176.0, 0.0]) && e.holds(&[-13_176.0, 0.0]));
        assert!(!e.holds(&[13_178.0, 0.0]) && !e.holds(&[0.0, -1e5]));
        assert!(Encoder { counts_per_rev: None }.holds(&[1e9, 1e9]));
    }

    #[test]
    fn quantization_error_is_below_one_count() {
        let e = Encoder { counts_per_rev: Some([1_024_000, 655_360].into()) };
        for k in -100..100 {
            let q = [k as f64 * 0.0137, -k as f64 * 0.0291];
            let c = e.read(&q.into());
            for i in 0..2 {
                let back = counts_to_rad(c[i], [1_024_000, 655_360][i]);
                let lsb = TAU / [1_024_000.0, 655_360.0][i];
                assert!(q[i] - back >= -1e-12 && q[i] - back < lsb, "{q:?} {c:?}");
            }
        }
    }
}
