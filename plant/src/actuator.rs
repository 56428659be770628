//! The motors' torque path: saturation at the motor's capability, optional DAC steps.

use hil_common::joints::Joints;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Actuator {
    /// 200 N m and 15 N m by default (section 4); a URDF arm's `<limit effort>`.
    pub limit_nm: Joints<f64>,
    /// 0: ideal DAC; else the DAC resolves +-limit in 2^bits steps.
    pub dac_bits: u32,
}

impl Actuator {
    /// Torque the motors produce for a command, and which joints saturated.
    pub fn apply(&self, tau_cmd_nm: &Joints<f64>) -> (Joints<f64>, Joints<bool>) {
        let mut out = tau_cmd_nm.map(|_| 0.0);
        let mut sat = tau_cmd_nm.map(|_| false);
        for i in 0..tau_cmd_nm.len().min(self.limit_nm.len()) {
            let lim = self.limit_nm[i];
            sat[i] = tau_cmd_nm[i].abs() > lim;
            let mut t = tau_cmd_nm[i].clamp(-lim, lim);
            if self.dac_bits > 0 {
                let step = 2.0 * lim / (2f64).powi(self.dac_bits as i32);
                t = ((t / step).round() * step).clamp(-lim, lim);
            }
            out[i] = t;
        }
        (out, sat)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn saturates_at_the_paper_limits() {
        let a = Actuator { limit_nm: [200.0, 15.0].into(), dac_bits: 0 };
        let (t, s) = a.apply(&[-250.0, 10.0].into());
        assert_eq!((t[0], t[1]), (-200.0, 10.0));
        assert_eq!(s, [true, false]);
    }

    #[test]
    fn dac_quantizes_to_its_steps() {
        let a = Actuator { limit_nm: [200.0, 16.0].into(), dac_bits: 4 };
        let (t, _) = a.apply(&[12.0, 1.1].into());
        assert_eq!((t[0], t[1]), (0.0, 2.0)); // steps of 25 and 2 N m
    }
}
