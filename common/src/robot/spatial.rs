//! The spatial (6D) algebra of rigid-body dynamics, after R. Featherstone, *Rigid Body
//! Dynamics Algorithms* (Springer, 2008), chapter 2, with each quantity kept as its two
//! 3D halves.
//!
//! - A motion vector (a velocity or an acceleration) is (angular w, linear v), v the
//!   velocity of the body-fixed point at the frame's origin.
//! - A force vector is (moment n about the origin, force f).
//! - [`Xform`] is the Plücker transform from a parent frame to a child frame.
//! - [`Inertia`] is a body's spatial inertia about a frame's origin.

use nalgebra::{Matrix3, Vector3};

/// A motion vector (w, v): rad/s and m/s, or rad/s^2 and m/s^2.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Motion {
    pub w: Vector3<f64>,
    pub v: Vector3<f64>,
}

/// A force vector (n, f): N m about the origin, and N.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Force {
    pub n: Vector3<f64>,
    pub f: Vector3<f64>,
}

impl Motion {
    pub fn zero() -> Motion {
        Motion { w: Vector3::zeros(), v: Vector3::zeros() }
    }

    /// A rotation about an axis through the origin: (axis * rate, 0).
    pub fn rotation(axis: &Vector3<f64>, rate: f64) -> Motion {
        Motion { w: axis * rate, v: Vector3::zeros() }
    }

    pub fn add(&self, o: &Motion) -> Motion {
        Motion { w: self.w + o.w, v: self.v + o.v }
    }

    /// The motion cross product self x m (Featherstone eq. 2.31).
    pub fn cross_motion(&self, m: &Motion) -> Motion {
        Motion { w: self.w.cross(&m.w), v: self.w.cross(&m.v) + self.v.cross(&m.w) }
    }

    /// The force cross product self x* f (Featherstone eq. 2.32).
    pub fn cross_force(&self, f: &Force) -> Force {
        Force { n: self.w.cross(&f.n) + self.v.cross(&f.f), f: self.w.cross(&f.f) }
    }
}

impl Force {
    pub fn zero() -> Force {
        Force { n: Vector3::zeros(), f: Vector3::zeros() }
    }

    pub fn add(&self, o: &Force) -> Force {
        Force { n: self.n + o.n, f: self.f + o.f }
    }
}

/// A rigid transform as a URDF writes it: the child frame's origin `r` and axes `rot`
/// (columns) in parent coordinates, so that x_parent = rot x_child + r.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Xform {
    pub rot: Matrix3<f64>,
    pub r: Vector3<f64>,
}

impl Default for Xform {
    fn default() -> Xform {
        Xform::identity()
    }
}

impl Xform {
    pub fn identity() -> Xform {
        Xform { rot: Matrix3::identity(), r: Vector3::zeros() }
    }

    /// `self` then `child` (the frame `child` places, expressed relative to `self`'s).
    pub fn then(&self, child: &Xform) -> Xform {
        Xform { rot: self.rot * child.rot, r: self.r + self.rot * child.r }
    }

    /// A motion vector in parent coordinates, in child coordinates (X m).
    pub fn motion_to_child(&self, m: &Motion) -> Motion {
        Motion { w: self.rot.tr_mul(&m.w), v: self.rot.tr_mul(&(m.v - self.r.cross(&m.w))) }
    }

    /// A force vector in child coordinates, in parent coordinates (X^T f).
    pub fn force_to_parent(&self, f: &Force) -> Force {
        let f_p = self.rot * f.f;
        Force { n: self.rot * f.n + self.r.cross(&f_p), f: f_p }
    }

    /// A spatial inertia in child coordinates, in parent coordinates (X^T I X).
    pub fn inertia_to_parent(&self, i: &Inertia) -> Inertia {
        let h = self.rot * i.h;
        let r = self.r;
        let rot_i = self.rot * i.i_o * self.rot.transpose();
        // sum over the body's points of m (|x|^2 1 - x x^T), x = rot y + r
        let cross = Matrix3::identity() * (2.0 * h.dot(&r)) - h * r.transpose() - r * h.transpose();
        Inertia { m: i.m, h: h + r * i.m, i_o: rot_i + j_of(&r) * i.m + cross }
    }
}

/// |x|^2 1 - x x^T: the rotational inertia of a unit point mass at x about the origin.
fn j_of(x: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::identity() * x.norm_squared() - x * x.transpose()
}

/// A body's spatial inertia about a frame's origin: mass m (kg), first moment h = m c
/// (kg m, c the centre of mass), rotational inertia about the origin i_o (kg m^2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inertia {
    pub m: f64,
    pub h: Vector3<f64>,
    pub i_o: Matrix3<f64>,
}

impl Default for Inertia {
    fn default() -> Inertia {
        Inertia::zero()
    }
}

impl Inertia {
    pub fn zero() -> Inertia {
        Inertia { m: 0.0, h: Vector3::zeros(), i_o: Matrix3::zeros() }
    }

    /// From a mass, its centre `com` and its rotational inertia about the centre `i_com`
    /// (parallel-axis theorem, Featherstone eq. 2.63).
    pub fn from_com(m: f64, com: &Vector3<f64>, i_com: &Matrix3<f64>) -> Inertia {
        Inertia { m, h: com * m, i_o: i_com + j_of(com) * m }
    }

    pub fn add(&self, o: &Inertia) -> Inertia {
        Inertia { m: self.m + o.m, h: self.h + o.h, i_o: self.i_o + o.i_o }
    }

    /// I m: the momentum of the body moving with m.
    pub fn times(&self, m: &Motion) -> Force {
        Force { n: self.i_o * m.w + self.h.cross(&m.v), f: m.v * self.m - self.h.cross(&m.w) }
    }
}

/// The rotation of URDF's `rpy` (roll about x, then pitch about y, then yaw about z, all
/// about the fixed axes): Rz(yaw) Ry(pitch) Rx(roll).
pub fn rpy(roll: f64, pitch: f64, yaw: f64) -> Matrix3<f64> {
    let (sr, cr) = roll.sin_cos();
    let (sp, cp) = pitch.sin_cos();
    let (sy, cy) = yaw.sin_cos();
    Matrix3::new(
        cy * cp,
        cy * sp * sr - sy * cr,
        cy * sp * cr + sy * sr,
        sy * cp,
        sy * sp * sr + cy * cr,
        sy * sp * cr - cy * sr,
        -sp,
        cp * sr,
        cp * cr,
    )
}

/// The rotation by `angle` (rad) about the unit `axis` (Rodrigues).
pub fn axis_angle(axis: &Vector3<f64>, angle: f64) -> Matrix3<f64> {
    let (s, c) = angle.sin_cos();
    // c 1 + s [a]x + (1 - c) a a^T
    let (x, y, z) = (axis.x, axis.y, axis.z);
    let t = 1.0 - c;
    Matrix3::new(
        c + t * x * x,
        t * x * y - s * z,
        t * x * z + s * y,
        t * x * y + s * z,
        c + t * y * y,
        t * y * z - s * x,
        t * x * z - s * y,
        t * y * z + s * x,
        c + t * z * z,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rpy_composes_fixed_axes_in_urdf_order() {
        let (r, p, y) = (0.3, -0.7, 1.1);
        let x = Vector3::x();
        let expect = axis_angle(&Vector3::z(), y) * axis_angle(&Vector3::y(), p) * axis_angle(&x, r);
        assert!((rpy(r, p, y) - expect).norm() < 1e-15);
    }

    #[test]
    fn an_inertia_moved_to_the_parent_is_the_parallel_axis_theorem() {
        // a point mass of 2 kg at the child's origin, the child 1 m along the parent's x
        let child = Inertia::from_com(2.0, &Vector3::zeros(), &Matrix3::zeros());
        let x = Xform { rot: axis_angle(&Vector3::z(), 0.4), r: Vector3::new(1.0, 0.0, 0.0) };
        let p = x.inertia_to_parent(&child);
        let direct = Inertia::from_com(2.0, &Vector3::new(1.0, 0.0, 0.0), &Matrix3::zeros());
        assert!((p.i_o - direct.i_o).norm() < 1e-15 && (p.h - direct.h).norm() < 1e-15);
        // and a rotated body's inertia about its centre turns with it
        let body = Inertia::from_com(
            1.5,
            &Vector3::new(0.1, 0.2, 0.3),
            &Matrix3::new(1.0, 0.1, 0.0, 0.1, 2.0, 0.2, 0.0, 0.2, 3.0),
        );
        let moved = x.inertia_to_parent(&body);
        let com = x.rot * Vector3::new(0.1, 0.2, 0.3) + x.r;
        let i_com = x.rot * Matrix3::new(1.0, 0.1, 0.0, 0.1, 2.0, 0.2, 0.0, 0.2, 3.0) * x.rot.transpose();
        let direct = Inertia::from_com(1.5, &com, &i_com);
        assert!((moved.i_o - direct.i_o).norm() < 1e-13 && (moved.h - direct.h).norm() < 1e-14);
    }

    #[test]
    fn power_is_the_same_in_either_frame() {
        // f . m is invariant: (X^T f) . m_parent = f . (X m_parent)
        let x = Xform { rot: rpy(0.2, 0.5, -1.0), r: Vector3::new(0.3, -0.2, 0.9) };
        let m = Motion { w: Vector3::new(0.5, -1.0, 2.0), v: Vector3::new(-0.3, 0.4, 0.1) };
        let f = Force { n: Vector3::new(1.0, 2.0, -0.5), f: Vector3::new(0.7, -0.1, 0.3) };
        let mc = x.motion_to_child(&m);
        let fp = x.force_to_parent(&f);
        let a = fp.n.dot(&m.w) + fp.f.dot(&m.v);
        let b = f.n.dot(&mc.w) + f.f.dot(&mc.v);
        assert!((a - b).abs() < 1e-14, "{a} {b}");
    }
    #[test]
    fn axis_angle_is_rodrigues_formula() {
        let a = Vector3::new(0.3, -0.5, 0.8).normalize();
        let k = a.cross_matrix();
        for angle in [0.0f64, 0.4, -2.1, 3.0] {
            let want = Matrix3::identity() + k * angle.sin() + k * k * (1.0 - angle.cos());
            let r = axis_angle(&a, angle);
            assert!((r - want).amax() < 1e-15, "{r} {want}");
            assert!((r * a - a).amax() < 1e-15 && (r.transpose() * r - Matrix3::identity()).amax() < 1e-15);
        }
    }
}
