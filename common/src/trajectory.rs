//! The desired joint velocity of all the paper's experiments, eq. (21), kept as printed.
//!
//! Each joint is qd'_i(t) = a t^2 E + b t^2 E sin(w t) + c (1 - E) cos(w t), E = exp(-alpha t^3).

use crate::joints::Joints;
use nalgebra::{RealField, Vector2};

/// One joint of eq. (21).
#[derive(Debug, Clone, Copy)]
pub struct JointProfile {
    pub a: f64,
    pub b: f64,
    pub c: f64,
    /// angular frequency w (rad/s)
    pub w_rad_s: f64,
    /// decay rate alpha of E = exp(-alpha t^3) (1/s^3)
    pub alpha: f64,
}

/// Trial duration T (s), section 4.1: eq. (21)'s motion is the paper's over it.
pub const PAPER_DURATION_S: f64 = 10.0;

/// eq. (21), joint 1 and joint 2.
pub const EQ21: [JointProfile; 2] = [
    JointProfile { a: 4.71, b: 1.05, c: 2.62, w_rad_s: 15.0, alpha: 2.0 },
    JointProfile { a: 5.65, b: 11.78, c: 7.64, w_rad_s: 3.5, alpha: 1.8 },
];

/// The paper's printed bounds (22)-(23) on |qd'_i| (deg/s). They are approximate for
/// eq. (21) as printed: the computed maxima are about 164 and 437.7 deg/s.
pub const PRINTED_BOUNDS_DEG_S: [f64; 2] = [149.5, 437.2];

impl JointProfile {
    /// qd'_i(t) (rad/s).
    pub fn velocity<T: RealField + Copy>(&self, t: T) -> T {
        let (a, b, c, w, al) = self.coeffs::<T>();
        let t2 = t * t;
        let e = (-al * t2 * t).exp();
        let (s, co) = (w * t).sin_cos();
        a * t2 * e + b * t2 * e * s + c * (T::one() - e) * co
    }

    /// qd''_i(t) (rad/s^2), the analytic derivative of [`Self::velocity`].
    pub fn acceleration<T: RealField + Copy>(&self, t: T) -> T {
        let (a, b, c, w, al) = self.coeffs::<T>();
        let (two, three): (T, T) = (nalgebra::convert(2.0), nalgebra::convert(3.0));
        let t2 = t * t;
        let e = (-al * t2 * t).exp();
        let de = -three * al * t2 * e;
        let (s, co) = (w * t).sin_cos();
        a * (two * t * e + t2 * de)
            + b * (two * t * e * s + t2 * de * s + t2 * e * w * co)
            + c * (-de * co - (T::one() - e) * w * s)
    }

    fn coeffs<T: RealField + Copy>(&self) -> (T, T, T, T, T) {
        let f = |x: f64| -> T { nalgebra::convert(x) };
        (f(self.a), f(self.b), f(self.c), f(self.w_rad_s), f(self.alpha))
    }
}

/// qd'(t), eq. (21).
pub fn desired_velocity<T: RealField + Copy>(t: T) -> Vector2<T> {
    Vector2::new(EQ21[0].velocity(t), EQ21[1].velocity(t))
}

/// qd''(t), the feedforward acceleration of eqs. (13), (15), (18).
pub fn desired_acceleration<T: RealField + Copy>(t: T) -> Vector2<T> {
    Vector2::new(EQ21[0].acceleration(t), EQ21[1].acceleration(t))
}

/// max over t in [0, t_end_s] of |qd'_i(t)| on a grid of `step_s`, and where it is reached.
pub fn max_abs_velocity(t_end_s: f64, step_s: f64) -> [(f64, f64); 2] {
    let n = (t_end_s / step_s).round() as usize;
    let mut best = [(0.0f64, 0.0f64); 2];
    for k in 0..=n {
        let t = k as f64 * step_s;
        let v = desired_velocity(t);
        for i in 0..2 {
            if v[i].abs() > best[i].0 {
                best[i] = (v[i].abs(), t);
            }
        }
    }
    best
}

/// One joint's desired velocity as a sinusoid, qd'_i(t) = A sin(2 pi f t + phi), for an
/// arm other than the paper's (eq. 21 is the paper's two joints).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Sine {
    pub amplitude_rad_s: f64,
    pub frequency_hz: f64,
    pub phase_rad: f64,
}

impl Sine {
    fn w_rad_s(&self) -> f64 {
        std::f64::consts::TAU * self.frequency_hz
    }

    pub fn velocity(&self, t_s: f64) -> f64 {
        self.amplitude_rad_s * (self.w_rad_s() * t_s + self.phase_rad).sin()
    }

    pub fn acceleration(&self, t_s: f64) -> f64 {
        self.amplitude_rad_s * self.w_rad_s() * (self.w_rad_s() * t_s + self.phase_rad).cos()
    }

    /// The least and the greatest position over t in [0, t_end_s] (rad) of the joint
    /// starting at `q0_rad`: q(t) = q0 + (A / w) (cos phi - cos(w t + phi)), w = 2 pi f
    /// (q0 + A sin(phi) t when f = 0).
    pub fn position_range(&self, q0_rad: f64, t_end_s: f64) -> (f64, f64) {
        let (a, w, phi) = (self.amplitude_rad_s, self.w_rad_s(), self.phase_rad);
        if w == 0.0 {
            let end = q0_rad + a * phi.sin() * t_end_s;
            return (q0_rad.min(end), q0_rad.max(end));
        }
        // cos over the phases [phi, phi + w t_end]: 1 at a multiple of 2 pi inside, -1 at
        // an odd multiple of pi, else at an end
        let (th0, th1) = (phi, phi + w * t_end_s);
        let tau = std::f64::consts::TAU;
        let reaches = |at: f64| (((th0 - at) / tau).ceil() * tau + at) <= th1;
        let (c0, c1) = (th0.cos(), th1.cos());
        let c_max = if reaches(0.0) { 1.0 } else { c0.max(c1) };
        let c_min = if reaches(std::f64::consts::PI) { -1.0 } else { c0.min(c1) };
        let (p, q) = (q0_rad + a / w * (c0 - c_max), q0_rad + a / w * (c0 - c_min));
        (p.min(q), p.max(q))
    }

    /// q(t) = q0 + (A / w) (cos phi - cos(w t + phi)), w = 2 pi f (q0 + A sin(phi) t when
    /// f = 0): the position of the joint that starts at `q0_rad` and follows the motion.
    pub fn position(&self, q0_rad: f64, t_s: f64) -> f64 {
        let w = self.w_rad_s();
        if w > 0.0 {
            q0_rad + self.amplitude_rad_s / w * (self.phase_rad.cos() - (w * t_s + self.phase_rad).cos())
        } else {
            q0_rad + self.amplitude_rad_s * self.phase_rad.sin() * t_s
        }
    }

    /// (qd'_i(t), qd''_i(t)) from one sine and cosine of the phase.
    pub fn velocity_and_acceleration(&self, t_s: f64) -> (f64, f64) {
        let (s, c) = (self.w_rad_s() * t_s + self.phase_rad).sin_cos();
        (self.amplitude_rad_s * s, self.amplitude_rad_s * self.w_rad_s() * c)
    }
}

/// The desired motion of a trial: eq. (21) (the paper's two joints) or one [`Sine`] per
/// joint. Eq. (21) goes through [`desired_velocity`], so the paper's runs are unchanged.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Motion {
    Eq21,
    Sines(Joints<Sine>),
}

impl Motion {
    /// The joints it moves.
    pub fn joints(&self) -> usize {
        match self {
            Motion::Eq21 => 2,
            Motion::Sines(s) => s.len(),
        }
    }

    /// qd'(t) (rad/s).
    pub fn velocity(&self, t_s: f64) -> Joints<f64> {
        match self {
            Motion::Eq21 => desired_velocity(t_s).into(),
            Motion::Sines(s) => s.map(|j| j.velocity(t_s)),
        }
    }

    /// qd''(t) (rad/s^2).
    pub fn acceleration(&self, t_s: f64) -> Joints<f64> {
        match self {
            Motion::Eq21 => desired_acceleration(t_s).into(),
            Motion::Sines(s) => s.map(|j| j.acceleration(t_s)),
        }
    }

    /// (qd'(t), qd''(t)), what a controller needs at a tick: for sinusoids one sine and
    /// cosine a joint, not two (eq. (21) as [`Motion::velocity`] and [`Motion::acceleration`]).
    pub fn velocity_and_acceleration(&self, t_s: f64) -> (Joints<f64>, Joints<f64>) {
        match self {
            Motion::Eq21 => (self.velocity(t_s), self.acceleration(t_s)),
            Motion::Sines(s) => {
                let both = s.map(|j| j.velocity_and_acceleration(t_s));
                (both.map(|(v, _)| v), both.map(|(_, a)| a))
            }
        }
    }

    /// The largest |qd'_i| the motion can reach, per joint (eq. 21: over a 10-s trial).
    pub fn peak_velocity_rad_s(&self) -> Joints<f64> {
        match self {
            Motion::Eq21 => max_abs_velocity(PAPER_DURATION_S, 1e-3).map(|(v, _)| v).into(),
            Motion::Sines(s) => s.map(|j| j.amplitude_rad_s.abs()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One sine and cosine a joint give what velocity and acceleration give apart.
    /// A joint's position range over a trial is the integral's, sampled finely.
    #[test]
    fn the_position_range_is_the_integrals() {
        let s = Sine { amplitude_rad_s: 0.8, frequency_hz: 0.37, phase_rad: 0.9 };
        for (sine, q0, t_end) in [
            (s, 0.3, 10.0),
            (s, -1.0, 0.4),
            (Sine { amplitude_rad_s: -1.3, frequency_hz: 0.5, phase_rad: -2.0 }, 0.0, 1.7),
            (Sine { amplitude_rad_s: 0.5, frequency_hz: 0.0, phase_rad: -0.4 }, 2.0, 3.0),
        ] {
            let (lo, hi) = sine.position_range(q0, t_end);
            let (mut q, mut q_lo, mut q_hi, dt) = (q0, q0, q0, t_end / 200_000.0);
            for k in 0..200_000 {
                // the midpoint rule: exact to dt^2
                q += sine.velocity((k as f64 + 0.5) * dt) * dt;
                (q_lo, q_hi) = (q_lo.min(q), q_hi.max(q));
            }
            assert!((lo - q_lo).abs() < 1e-6 && (hi - q_hi).abs() < 1e-6, "{sine:?}: {lo} {hi} against {q_lo} {q_hi}");
        }
    }

    #[test]
    fn velocity_and_acceleration_together_are_each_alone() {
        let s = Sine { amplitude_rad_s: 0.8, frequency_hz: 0.37, phase_rad: 0.9 };
        let m = Motion::Sines([s, Sine { phase_rad: -2.0, ..s }, Sine { frequency_hz: 1.1, ..s }].into());
        for k in 0..500 {
            let t = f64::from(k) * 0.0137;
            let (v, a) = m.velocity_and_acceleration(t);
            let (v1, a1) = (m.velocity(t), m.acceleration(t));
            for j in 0..3 {
                assert!((v[j] - v1[j]).abs() <= 1e-15 && (a[j] - a1[j]).abs() <= 1e-14, "{t}: {v:?} {v1:?}");
            }
        }
        assert_eq!(
            Motion::Eq21.velocity_and_acceleration(0.3),
            (Motion::Eq21.velocity(0.3), Motion::Eq21.acceleration(0.3))
        );
    }

    #[test]
    fn analytic_derivative_matches_central_difference() {
        let eps = 1e-6;
        for k in 0..=2000 {
            let t = k as f64 * 0.005;
            let fd = (desired_velocity(t + eps) - desired_velocity(t - eps)) / (2.0 * eps);
            let an = desired_acceleration(t);
            assert!((fd - an).norm() < 1e-5 * (1.0 + an.norm()), "t = {t}: fd {fd:?} vs {an:?}");
        }
    }

    #[test]
    fn starts_at_rest() {
        assert_eq!(desired_velocity(0.0f64), Vector2::zeros());
    }

    /// The maxima of eq. (21) as printed, set beside the paper's bounds (22)-(23).
    #[test]
    fn maxima_beside_printed_bounds() {
        let [(m1, t1), (m2, _)] = max_abs_velocity(10.0, 1e-4);
        let (d1, d2) = (m1.to_degrees(), m2.to_degrees());
        println!("max |qd'1| = {d1:.1} deg/s at t = {t1:.3} s (printed bound {})", PRINTED_BOUNDS_DEG_S[0]);
        println!("max |qd'2| = {d2:.1} deg/s (printed bound {})", PRINTED_BOUNDS_DEG_S[1]);
        // joint 1 peaks above its printed bound in the transient, near t = 0.85 s
        assert!(d1 > PRINTED_BOUNDS_DEG_S[0] && (160.0..168.0).contains(&d1), "{d1}");
        assert!((0.8..0.9).contains(&t1), "{t1}");
        // joint 2: the steady amplitude 7.64 rad/s is 437.7 deg/s
        assert!((d2 - 7.64f64.to_degrees()).abs() < 0.5, "{d2}");
        assert!((d2 - PRINTED_BOUNDS_DEG_S[1]).abs() < 1.0);
    }

    #[test]
    fn f32_and_f64_agree() {
        for k in 0..100 {
            let t = k as f64 * 0.1;
            let d = desired_velocity(t as f32).map(|x| x as f64) - desired_velocity(t);
            assert!(d.norm() < 1e-4);
        }
    }
}
