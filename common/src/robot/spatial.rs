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

/// The constant rotation about x in a joint's transform, Rx(b): the joint's twist (the
/// angle between its axis and the previous joint's, about their common normal). The
/// twists of most arms' URDFs are quarter and half turns, which move coordinates
/// without a product; any other angle by its cosine and sine.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Twist {
    None,
    Quarter,
    MinusQuarter,
    Half,
    Angle { c: f64, s: f64 },
}

impl Twist {
    /// Rx(b) of cosine `c` and sine `s`: a quarter or half turn where it is one within
    /// [`TWIST_SNAP`] (a URDF's pi/2 written to full precision leaves cos = 6e-17).
    pub fn of(c: f64, s: f64) -> Twist {
        let near = |x: f64, y: f64| (x - y).abs() <= TWIST_SNAP;
        match (c, s) {
            (c, s) if near(c, 1.0) && near(s, 0.0) => Twist::None,
            (c, s) if near(c, 0.0) && near(s, 1.0) => Twist::Quarter,
            (c, s) if near(c, 0.0) && near(s, -1.0) => Twist::MinusQuarter,
            (c, s) if near(c, -1.0) && near(s, 0.0) => Twist::Half,
            (c, s) => Twist::Angle { c, s },
        }
    }

    pub fn matrix(&self) -> Matrix3<f64> {
        let (c, s) = match *self {
            Twist::None => (1.0, 0.0),
            Twist::Quarter => (0.0, 1.0),
            Twist::MinusQuarter => (0.0, -1.0),
            Twist::Half => (-1.0, 0.0),
            Twist::Angle { c, s } => (c, s),
        };
        Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)
    }
}

/// A twist's products, of a kind known when compiled (no product for a quarter or half
/// turn, no test of the kind): the joint loops test a joint's [`Twist`] once
/// ([`with_twist!`]) and run their body compiled for its kind.
pub(crate) trait TwistOp: Copy {
    /// Rx(b) u.
    fn times(&self, u: &Vector3<f64>) -> Vector3<f64>;
    /// Rx(b)^T u.
    fn tr_times(&self, u: &Vector3<f64>) -> Vector3<f64>;
    /// Rx(b) I Rx(b)^T of a symmetric I.
    fn conjugate(&self, i: &Sym3) -> Sym3;
}

/// The twist kinds of [`Twist`], each its own type.
#[derive(Debug, Clone, Copy)]
pub(crate) struct NoTwist;
#[derive(Debug, Clone, Copy)]
pub(crate) struct QuarterTurn;
#[derive(Debug, Clone, Copy)]
pub(crate) struct MinusQuarterTurn;
#[derive(Debug, Clone, Copy)]
pub(crate) struct HalfTurn;
#[derive(Debug, Clone, Copy)]
pub(crate) struct AngleTwist {
    pub c: f64,
    pub s: f64,
}

impl TwistOp for NoTwist {
    #[inline(always)]
    fn times(&self, u: &Vector3<f64>) -> Vector3<f64> {
        *u
    }
    #[inline(always)]
    fn tr_times(&self, u: &Vector3<f64>) -> Vector3<f64> {
        *u
    }
    #[inline(always)]
    fn conjugate(&self, i: &Sym3) -> Sym3 {
        *i
    }
}

impl TwistOp for QuarterTurn {
    #[inline(always)]
    fn times(&self, u: &Vector3<f64>) -> Vector3<f64> {
        Vector3::new(u.x, -u.z, u.y)
    }
    #[inline(always)]
    fn tr_times(&self, u: &Vector3<f64>) -> Vector3<f64> {
        Vector3::new(u.x, u.z, -u.y)
    }
    #[inline(always)]
    fn conjugate(&self, i: &Sym3) -> Sym3 {
        Sym3 { xx: i.xx, yy: i.zz, zz: i.yy, xy: -i.xz, xz: i.xy, yz: -i.yz }
    }
}

impl TwistOp for MinusQuarterTurn {
    #[inline(always)]
    fn times(&self, u: &Vector3<f64>) -> Vector3<f64> {
        Vector3::new(u.x, u.z, -u.y)
    }
    #[inline(always)]
    fn tr_times(&self, u: &Vector3<f64>) -> Vector3<f64> {
        Vector3::new(u.x, -u.z, u.y)
    }
    #[inline(always)]
    fn conjugate(&self, i: &Sym3) -> Sym3 {
        Sym3 { xx: i.xx, yy: i.zz, zz: i.yy, xy: i.xz, xz: -i.xy, yz: -i.yz }
    }
}

impl TwistOp for HalfTurn {
    #[inline(always)]
    fn times(&self, u: &Vector3<f64>) -> Vector3<f64> {
        Vector3::new(u.x, -u.y, -u.z)
    }
    #[inline(always)]
    fn tr_times(&self, u: &Vector3<f64>) -> Vector3<f64> {
        Vector3::new(u.x, -u.y, -u.z)
    }
    #[inline(always)]
    fn conjugate(&self, i: &Sym3) -> Sym3 {
        Sym3 { xy: -i.xy, xz: -i.xz, ..*i }
    }
}

impl TwistOp for AngleTwist {
    #[inline(always)]
    fn times(&self, u: &Vector3<f64>) -> Vector3<f64> {
        let (c, s) = (self.c, self.s);
        Vector3::new(u.x, c * u.y - s * u.z, s * u.y + c * u.z)
    }
    #[inline(always)]
    fn tr_times(&self, u: &Vector3<f64>) -> Vector3<f64> {
        let (c, s) = (self.c, self.s);
        Vector3::new(u.x, c * u.y + s * u.z, -s * u.y + c * u.z)
    }
    #[inline(always)]
    fn conjugate(&self, i: &Sym3) -> Sym3 {
        let Sym3 { xx, yy, zz, xy, xz, yz } = *i;
        let (c, s) = (self.c, self.s);
        let (cc, ss, cs) = (c * c, s * s, c * s);
        let t = 2.0 * cs * yz;
        Sym3 {
            xx,
            yy: cc * yy + ss * zz - t,
            zz: ss * yy + cc * zz + t,
            yz: cs * (yy - zz) + (cc - ss) * yz,
            xy: c * xy - s * xz,
            xz: s * xy + c * xz,
        }
    }
}

/// Runs `$body` with `$x` a [`JointXform`] of `$xform`'s twist kind as its own type
/// ([`TwistOp`]): one test of the kind for all the products in the body.
macro_rules! with_twist {
    ($xform:expr, |$x:ident| $body:expr) => {{
        let xf = &$xform;
        match xf.twist {
            $crate::robot::spatial::Twist::None => {
                let $x = xf.with($crate::robot::spatial::NoTwist);
                $body
            }
            $crate::robot::spatial::Twist::Quarter => {
                let $x = xf.with($crate::robot::spatial::QuarterTurn);
                $body
            }
            $crate::robot::spatial::Twist::MinusQuarter => {
                let $x = xf.with($crate::robot::spatial::MinusQuarterTurn);
                $body
            }
            $crate::robot::spatial::Twist::Half => {
                let $x = xf.with($crate::robot::spatial::HalfTurn);
                $body
            }
            $crate::robot::spatial::Twist::Angle { c, s } => {
                let $x = xf.with($crate::robot::spatial::AngleTwist { c, s });
                $body
            }
        }
    }};
}
pub(crate) use with_twist;

/// How near a twist's cosine and sine must be to a quarter or half turn's to be one.
pub const TWIST_SNAP: f64 = 1e-15;

/// The six entries of a symmetric 3 x 3 matrix.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Sym3 {
    xx: f64,
    yy: f64,
    zz: f64,
    xy: f64,
    xz: f64,
    yz: f64,
}

impl Sym3 {
    fn of(m: &Matrix3<f64>) -> Sym3 {
        Sym3 { xx: m[(0, 0)], yy: m[(1, 1)], zz: m[(2, 2)], xy: m[(1, 0)], xz: m[(2, 0)], yz: m[(2, 1)] }
    }

    fn matrix(&self) -> Matrix3<f64> {
        let Sym3 { xx, yy, zz, xy, xz, yz } = *self;
        Matrix3::new(xx, xy, xz, xy, yy, yz, xz, yz, zz)
    }

    /// Rz I Rz^T, Rz of cosine `c` and sine `s`.
    #[inline(always)]
    fn turned_about_z(&self, c: f64, s: f64) -> Sym3 {
        let Sym3 { xx, yy, zz, xy, xz, yz } = *self;
        let (cc, ss, cs) = (c * c, s * s, c * s);
        let t = 2.0 * cs * xy;
        Sym3 {
            xx: cc * xx + ss * yy - t,
            yy: ss * xx + cc * yy + t,
            zz,
            xy: cs * (xx - yy) + (cc - ss) * xy,
            xz: c * xz - s * yz,
            yz: s * xz + c * yz,
        }
    }
}

/// A revolute joint's transform from its parent body's frame to its body's at joint
/// angle theta: rotation Rx(twist) Rz(theta) (child to parent coordinates), the body's
/// origin `r` in the parent's frame. The same transform as an [`Xform`] of that rotation,
/// each product of the general 3 x 3 rotation (15 flops a vector) taken as Rz's (6) and
/// the twist's (none for a quarter turn).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointXform {
    pub twist: Twist,
    /// cos theta, sin theta.
    pub c: f64,
    pub s: f64,
    pub r: Vector3<f64>,
}

impl Default for JointXform {
    fn default() -> JointXform {
        JointXform { twist: Twist::None, c: 1.0, s: 0.0, r: Vector3::zeros() }
    }
}

impl JointXform {
    /// The rotation as a matrix.
    pub fn rot(&self) -> Matrix3<f64> {
        self.twist.matrix() * Matrix3::new(self.c, -self.s, 0.0, self.s, self.c, 0.0, 0.0, 0.0, 1.0)
    }

    /// The same transform with its twist as `twist`, of its kind ([`with_twist!`]).
    #[inline(always)]
    pub(crate) fn with<T: TwistOp>(&self, twist: T) -> Twisted<'_, T> {
        Twisted { x: self, twist }
    }

    /// [`Xform::motion_to_child`].
    pub fn motion_to_child(&self, m: &Motion) -> Motion {
        with_twist!(self, |x| x.motion_to_child(m))
    }

    /// [`Xform::force_to_parent`].
    pub fn force_to_parent(&self, f: &Force) -> Force {
        with_twist!(self, |x| x.force_to_parent(f))
    }

    /// [`Xform::inertia_to_parent`].
    pub fn inertia_to_parent(&self, i: &Inertia) -> Inertia {
        with_twist!(self, |x| x.inertia_to_parent(i))
    }
}

/// A [`JointXform`] with its twist's kind as a type ([`with_twist!`]).
#[derive(Clone, Copy)]
pub(crate) struct Twisted<'a, T> {
    x: &'a JointXform,
    twist: T,
}

impl<T: TwistOp> Twisted<'_, T> {
    /// E u, child to parent coordinates.
    #[inline(always)]
    fn times(&self, u: &Vector3<f64>) -> Vector3<f64> {
        self.twist.times(&Vector3::new(self.x.c * u.x - self.x.s * u.y, self.x.s * u.x + self.x.c * u.y, u.z))
    }

    /// E^T u, parent to child coordinates.
    #[inline(always)]
    pub(crate) fn tr_times(&self, u: &Vector3<f64>) -> Vector3<f64> {
        let t = self.twist.tr_times(u);
        Vector3::new(self.x.c * t.x + self.x.s * t.y, self.x.c * t.y - self.x.s * t.x, t.z)
    }

    /// [`JointXform::motion_to_child`].
    #[inline(always)]
    pub(crate) fn motion_to_child(&self, m: &Motion) -> Motion {
        Motion { w: self.tr_times(&m.w), v: self.tr_times(&(m.v - self.x.r.cross(&m.w))) }
    }

    /// [`JointXform::force_to_parent`].
    #[inline(always)]
    pub(crate) fn force_to_parent(&self, f: &Force) -> Force {
        let f_p = self.times(&f.f);
        Force { n: self.times(&f.n) + self.x.r.cross(&f_p), f: f_p }
    }

    /// The z moment of [`Twisted::force_to_parent`] alone (what CRBA keeps of its last
    /// step; the rest of the products are not computed).
    #[inline(always)]
    pub(crate) fn moment_z_to_parent(&self, f: &Force) -> f64 {
        let f_p = self.times(&f.f);
        self.times(&f.n).z + self.x.r.x * f_p.y - self.x.r.y * f_p.x
    }

    /// [`JointXform::inertia_to_parent`], on the six entries of the symmetric I: E I E^T by the
    /// two rotations, then the parallel-axis terms m J(r) + 2 (h.r) 1 - h r^T - r h^T
    /// (h = E h_child) as s 1 - (r u^T + h r^T), u = m r + h, s = m |r|^2 + 2 h.r.
    #[inline(always)]
    pub(crate) fn inertia_to_parent(&self, i: &Inertia) -> Inertia {
        let h = self.times(&i.h);
        let rot = self.twist.conjugate(&Sym3::of(&i.i_o).turned_about_z(self.x.c, self.x.s));
        let (r, m) = (&self.x.r, i.m);
        let u = r * m + h;
        let s = m * r.norm_squared() + 2.0 * h.dot(r);
        let t = Sym3 {
            xx: rot.xx + s - (r.x * u.x + h.x * r.x),
            yy: rot.yy + s - (r.y * u.y + h.y * r.y),
            zz: rot.zz + s - (r.z * u.z + h.z * r.z),
            xy: rot.xy - (r.x * u.y + h.x * r.y),
            xz: rot.xz - (r.x * u.z + h.x * r.z),
            yz: rot.yz - (r.y * u.z + h.y * r.z),
        };
        Inertia { m, h: u, i_o: t.matrix() }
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

/// sin x and cos x within an ulp of libm's, for a joint angle on the dynamics' hot path
/// (glibc's `sincos` takes about three times the instructions: it saves and restores the
/// floating-point environment). fdlibm's method: x less the nearest multiple k of pi/2
/// in two parts (Cody and Waite; `pio2_1` of 33 bits, so k pio2_1 is exact for
/// |k| < 2^20), the remainder as a head and a tail, then `__kernel_sin` and
/// `__kernel_cos` on |r| <= pi/4 (errors under 2^-58). libm's own for NaN and
/// infinities and where the remainder loses over 16 bits to cancellation (fdlibm's
/// second reduction step): x within about 1e-5 |x| of a multiple of pi/2, which is every
/// |x| past 65536 pi/4 (51 472; the test of 2^19 only keeps k exact before it).
pub fn sin_cos(x: f64) -> (f64, f64) {
    const INV_PIO2: f64 = 6.366_197_723_675_813_824_33e-1;
    const PIO2_1: f64 = 1.570_796_326_734_125_614_17;
    const PIO2_1T: f64 = 6.077_100_506_506_192_249_32e-11;
    const S: [f64; 6] = [
        -1.666_666_666_666_663_243_48e-1,
        8.333_333_333_322_489_461_24e-3,
        -1.984_126_982_985_794_931_34e-4,
        2.755_731_370_707_006_767_89e-6,
        -2.505_076_025_340_686_341_95e-8,
        1.589_690_995_211_550_102_21e-10,
    ];
    const C: [f64; 6] = [
        4.166_666_666_666_660_190_37e-2,
        -1.388_888_888_887_410_957_49e-3,
        2.480_158_728_947_672_941_78e-5,
        -2.755_731_435_139_066_330_35e-7,
        2.087_572_321_298_174_827_90e-9,
        -1.135_964_755_778_819_482_65e-11,
    ];
    if !(x.abs() < 524_288.0) {
        return x.sin_cos();
    }
    // the nearest integer by adding and taking away 1.5 x 2^52 (round to nearest even;
    // `f64::round` is a call into libm on x86-64's baseline)
    const ROUND: f64 = 6_755_399_441_055_744.0;
    let k = (x * INV_PIO2 + ROUND) - ROUND;
    let (r, w) = (x - k * PIO2_1, k * PIO2_1T);
    let y0 = r - w;
    if k != 0.0 && y0.abs() < x.abs() * (1.0 / 65_536.0) {
        return x.sin_cos();
    }
    let y1 = (r - y0) - w;
    let (z, zz) = (y0 * y0, y0 * y0 * y0 * y0);
    let rs = S[1] + z * (S[2] + z * S[3]) + z * zz * (S[4] + z * S[5]);
    let v = z * y0;
    let s = y0 - ((z * (0.5 * y1 - v * rs) - y1) - v * S[0]);
    let rc = z * (C[0] + z * (C[1] + z * C[2])) + zz * zz * (C[3] + z * (C[4] + z * C[5]));
    let (hz, one_less) = (0.5 * z, 1.0 - 0.5 * z);
    let c = one_less + (((1.0 - one_less) - hz) + (z * rc - y0 * y1));
    match (k as i64) & 3 {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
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
    fn sin_cos_is_libms_within_an_ulp() {
        // joint angles, multiples of pi/2 and their neighbours, large arguments, specials
        let mut xs: Vec<f64> = (0..200_001).map(|k| (k as f64 - 100_000.0) * 1.37e-4).collect();
        for k in -40..=40 {
            let m = f64::from(k) * std::f64::consts::FRAC_PI_2;
            xs.extend([m, m.next_up(), m.next_down(), m + 1e-9, m - 1e-12]);
        }
        // and up to where the reduction hands over to libm (51 472), and past it
        xs.extend((0..20_000).map(|k| (k as f64 - 10_000.0) * 5.1471 + 0.123));
        xs.extend([1e-300, -0.0, 0.0, 1e3 + 0.1, 51_471.0, -51_471.9, -4.2e5, 524_287.9, 6e5, 1e300]);
        for x in xs {
            let ((s, c), (ls, lc)) = (sin_cos(x), x.sin_cos());
            for (got, want) in [(s, ls), (c, lc)] {
                let ulp = want.abs().max(f64::MIN_POSITIVE).next_up() - want.abs().max(f64::MIN_POSITIVE);
                assert!((got - want).abs() <= ulp.max(1e-300), "x = {x:e}: {got:e} against libm's {want:e}");
            }
        }
        let (s, c) = sin_cos(f64::NAN);
        assert!(s.is_nan() && c.is_nan());
        assert!(sin_cos(f64::INFINITY).0.is_nan());
    }

    #[test]
    fn a_joint_transform_is_the_general_transform_of_its_rotation() {
        let body = Inertia::from_com(
            1.5,
            &Vector3::new(0.1, -0.2, 0.3),
            &Matrix3::new(1.0, 0.1, -0.05, 0.1, 2.0, 0.2, -0.05, 0.2, 3.0),
        );
        let m = Motion { w: Vector3::new(0.5, -1.0, 2.0), v: Vector3::new(-0.3, 0.4, 0.1) };
        let f = Force { n: Vector3::new(1.0, 2.0, -0.5), f: Vector3::new(0.7, -0.1, 0.3) };
        let b: f64 = 0.7;
        let twists = [Twist::None, Twist::Quarter, Twist::MinusQuarter, Twist::Half, Twist::of(b.cos(), b.sin())];
        for (k, twist) in twists.into_iter().enumerate() {
            let rx = axis_angle(
                &Vector3::x(),
                [0.0, 1.0, -1.0, 2.0, 0.0][k] * std::f64::consts::FRAC_PI_2 + [0.0, 0.0, 0.0, 0.0, b][k],
            );
            assert!((twist.matrix() - rx).norm() < 1e-15, "{twist:?}");
            let theta = 0.3 + k as f64;
            let j = JointXform { twist, c: theta.cos(), s: theta.sin(), r: Vector3::new(0.2, -0.4, 0.9) };
            let x = Xform { rot: rx * axis_angle(&Vector3::z(), theta), r: j.r };
            assert!((j.rot() - x.rot).norm() < 1e-15);
            let (mj, mx) = (j.motion_to_child(&m), x.motion_to_child(&m));
            assert!((mj.w - mx.w).norm() + (mj.v - mx.v).norm() < 1e-14, "{twist:?}");
            let (fj, fx) = (j.force_to_parent(&f), x.force_to_parent(&f));
            assert!((fj.n - fx.n).norm() + (fj.f - fx.f).norm() < 1e-14, "{twist:?}");
            let (ij, ix) = (j.inertia_to_parent(&body), x.inertia_to_parent(&body));
            assert!((ij.i_o - ix.i_o).norm() < 1e-14 && (ij.h - ix.h).norm() < 1e-15 && ij.m == ix.m, "{twist:?}");
        }
        assert_eq!(Twist::of(6.123e-17, -1.0), Twist::MinusQuarter);
        assert!(matches!(Twist::of((1.5708f64).cos(), (1.5708f64).sin()), Twist::Angle { .. }));
    }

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
