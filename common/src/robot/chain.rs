//! The serial chain of a URDF from a base link to a tip link, as the bodies the
//! dynamics moves.
//!
//! Inputs: a [`Urdf`], optional base and tip links. Output: a [`SerialArm`], one body per
//! revolute joint of the chain, each body the joint's child link with every link fixed to
//! it (fixed joints, and joints off the chain or past the tip, which stay at zero: the
//! `locked` list), its inertia in the joint's frame. Links before the first revolute joint
//! are fixed to the base and do not move.
//!
//! Each body's frame is the URDF's joint frame turned so that the joint's axis is z, then
//! turned about that axis so that the next joint's frame is reached by a twist about x
//! (modified Denavit-Hartenberg frames, J. Craig, *Introduction to Robotics*, 3rd ed.,
//! 2005, section 3.4, with the origins kept where the URDF puts them): a joint's transform
//! is Rx(twist) Rz(q + offset) and a translation ([`super::spatial::JointXform`]), for any
//! chain the same motion as the URDF's.

use super::spatial::{self, Inertia, JointXform, Twist, Xform};
use super::urdf::{JointKind, Limits, Urdf, UrdfJoint};
use super::{RobotError, STANDARD_GRAVITY_M_S2};
use nalgebra::Vector3;
use std::path::Path;

/// One revolute joint of the chain and the body it moves.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmJoint {
    pub name: String,
    /// The twist from the previous body's frame (for the first joint, the base's turned
    /// about z by [`SerialArm::base_turn`]) to this joint's: the fixed joints between
    /// folded in.
    pub twist: Twist,
    /// This joint's origin in the previous body's frame (that frame as for `twist`, m).
    pub origin_m: Vector3<f64>,
    /// The angle of the body's frame about the axis at q = 0 (rad).
    pub offset_rad: f64,
    /// The body moved by this joint (its child link and what is fixed to it), in its
    /// frame.
    pub body: Inertia,
    pub limits: Option<Limits>,
    pub damping_nms: f64,
    pub friction_nm: f64,
}

/// A serial arm: its revolute joints from base to tip, and gravity in the base's frame.
#[derive(Debug, Clone, PartialEq)]
pub struct SerialArm {
    pub name: String,
    pub base: String,
    pub tip: String,
    pub joints: Vec<ArmJoint>,
    /// Joints off the chain or past the tip, held at zero as part of a body.
    pub locked: Vec<String>,
    /// The URDF's `<mesh>` references, not read (the bench takes inertials only).
    pub ignored_meshes: usize,
    /// Links whose inertia is slightly off a physical body's, read as written (names with
    /// the share, [`super::urdf::TRIANGLE_TOLERANCE`]).
    pub inexact_inertias: Vec<String>,
    /// Links whose principal moments were replaced by their mean
    /// ([`super::urdf::ReadOptions::balance_inertia`]; names with how far off they were).
    pub balanced_inertias: Vec<String>,
    /// Gravity's acceleration in the base frame (m/s^2): (0, 0, -9.81) by default.
    pub gravity_m_s2: Vector3<f64>,
    /// cos and sin of the angle about z from the base's frame to the frame the first
    /// joint's twist starts from.
    pub base_turn: (f64, f64),
}

impl SerialArm {
    /// The arm in the URDF file `path`, from `base` to `tip` (default: the URDF's root
    /// and the end of its longest chain of revolute joints).
    pub fn from_urdf_file(path: &Path, base: Option<&str>, tip: Option<&str>) -> Result<SerialArm, RobotError> {
        SerialArm::from_urdf(&Urdf::read(path)?, path, base, tip)
    }

    /// The arm in URDF `text` (read from `path`, which names it in errors).
    pub fn from_urdf_text(
        text: &str,
        path: &Path,
        base: Option<&str>,
        tip: Option<&str>,
    ) -> Result<SerialArm, RobotError> {
        SerialArm::from_urdf(&Urdf::parse(text, path)?, path, base, tip)
    }

    /// The paper's arm from its URDF ([`super::PAPER_URDF`], Table 1), from `base` to `tip`,
    /// with the paper's gravity 9.8 m/s^2.
    pub fn paper(base: Option<&str>, tip: Option<&str>) -> Result<SerialArm, RobotError> {
        let file = Path::new(super::PAPER_URDF_PATH);
        let mut arm = SerialArm::from_urdf(&Urdf::parse(super::PAPER_URDF, file)?, file, base, tip)?;
        arm.set_gravity(crate::arm::ArmParams::PAPER.g_m_s2);
        Ok(arm)
    }

    /// The arm of a parsed URDF; `file` names it in errors.
    pub fn from_urdf(u: &Urdf, file: &Path, base: Option<&str>, tip: Option<&str>) -> Result<SerialArm, RobotError> {
        let Chain { base, tip, path, moving } = Chain::of(u, file, base, tip)?;
        let (joints, locked, base_turn) = chain_joints(u, &path, &moving);
        // of the links the arm is made of (below its base)
        let links: Vec<_> = preorder(u, &base, |_| true).into_iter().filter_map(|(l, _)| u.link(l)).collect();
        let off = |balanced: bool| -> Vec<String> {
            let of = links.iter().filter(|l| l.balanced == balanced);
            of.filter_map(|l| l.inexact_by.map(|x| format!("{} ({:.2} %)", l.name, 100.0 * x))).collect()
        };
        let (inexact_inertias, balanced_inertias) = (off(false), off(true));
        let arm = SerialArm {
            name: u.name.clone(),
            base,
            tip,
            joints,
            locked,
            ignored_meshes: u.meshes,
            inexact_inertias,
            balanced_inertias,
            gravity_m_s2: Vector3::new(0.0, 0.0, -STANDARD_GRAVITY_M_S2),
            base_turn,
        };
        arm.check_physical(file)?;
        Ok(arm)
    }

    /// M(q) and g(q) finite, each joint moving some inertia about its axis, M(q) positive
    /// definite at q = 0: or forward dynamics has no answer.
    fn check_physical(&self, file: &Path) -> Result<(), RobotError> {
        let err = |element: String, what: String| RobotError::Urdf { file: file.to_path_buf(), element, what };
        let n = self.dof();
        let zero = vec![0.0; n];
        let m = self.mass_matrix(&zero);
        let g = self.gravity(&zero)?;
        let m_finite = (0..n).all(|i| (0..n).all(|j| m[(i, j)].is_finite()));
        if !m_finite || g.iter().any(|x| !x.is_finite()) {
            return Err(err(
                String::new(),
                "M(q) or g(q) is not finite at q = 0: masses or inertias too large for floating point".into(),
            ));
        }
        for (k, j) in self.joints.iter().enumerate() {
            if m[(k, k)].is_nan() || m[(k, k)] <= 0.0 {
                return Err(err(
                    format!("<joint name=\"{}\">", j.name),
                    "moves no inertia about its axis (the links after it have no <inertial>, or all on the axis)"
                        .into(),
                ));
            }
        }
        // a joint whose inertia is vanishing against the arm's (a 1e-30-kg link): its q''
        // is the torque over nothing, the step diverges at once; refused, naming it
        let largest = (0..n).map(|i| m[(i, i)]).fold(0.0f64, f64::max);
        for (k, j) in self.joints.iter().enumerate() {
            if m[(k, k)] < MIN_INERTIA_SHARE * largest || m[(k, k)] < MIN_INERTIA_KGM2 {
                return Err(err(
                    format!("<joint name=\"{}\">", j.name),
                    format!(
                        "moves {:e} kg m^2 about its axis at q = 0, against {largest:e} for the arm's heaviest joint: \
                         numerically massless (the links after it nearly weightless?); give them their masses and inertias",
                        m[(k, k)]
                    ),
                ));
            }
        }
        // singular, or so nearly that rounding decides: a pivot L_jj^2 a 1e-10th of M_jj
        let pivots = m.cholesky().map(|c| c.diagonal());
        let nearly_singular = pivots.is_none_or(|l| l.iter().enumerate().any(|(j, ljj)| ljj * ljj < 1e-10 * m[(j, j)]));
        if nearly_singular {
            return Err(err(
                String::new(),
                format!(
                    "M(q) is singular at q = 0, or so nearly that rounding decides: two joints of \"{}\" to \"{}\" move the same inertia the same way (a massless link between joints on one axis?), or the inertias are of scales f64 cannot hold together (1e308 beside 1?)",
                    self.base, self.tip
                ),
            ));
        }
        Ok(())
    }

    /// Gravity of `g_m_s2` along the base's -z.
    pub fn set_gravity(&mut self, g_m_s2: f64) {
        self.gravity_m_s2 = Vector3::new(0.0, 0.0, -g_m_s2);
    }

    /// Number of joints n.
    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    pub fn joint_names(&self) -> Vec<String> {
        self.joints.iter().map(|j| j.name.clone()).collect()
    }
}

/// The joints from a chain's base to its tip, and which of them move.
struct Chain<'a> {
    base: String,
    tip: String,
    /// The joints from the base down to the tip.
    path: Vec<&'a UrdfJoint>,
    /// The indices in `path` of the chain's actuated joints.
    moving: Vec<usize>,
}

impl<'a> Chain<'a> {
    /// The chain from `base` (the root by default) to `tip` (by default the end of the
    /// longest revolute run), refused when a joint on it cannot be, none moves or too
    /// many do.
    fn of(u: &'a Urdf, file: &Path, base: Option<&str>, tip: Option<&str>) -> Result<Chain<'a>, RobotError> {
        let err = |element: String, what: String| RobotError::Urdf { file: file.to_path_buf(), element, what };
        let base = base.unwrap_or_else(|| u.root()).to_owned();
        if u.link(&base).is_none() {
            return Err(err(String::new(), format!("no link \"{base}\" (the chain's base)")));
        }
        let tip = match tip {
            Some(t) => t.to_owned(),
            None => {
                let (chain_joints, _, tip) = longest_run(u, &base);
                if let Some((j, below)) = unsupported_above_joints(u, &base, chain_joints) {
                    let what = unsupported(j.kind).unwrap_or_default();
                    return Err(err(
                        format!("<joint name=\"{}\">", j.name),
                        format!(
                            "{what}; the arm goes on below it (revolute joints {}), as long as the default chain \
                             above it or longer: name the chain to run with --chain BASE,TIP (arm.chain)",
                            below.join(", ")
                        ),
                    ));
                }
                tip.to_owned()
            }
        };
        if u.link(&tip).is_none() {
            return Err(err(String::new(), format!("no link \"{tip}\" (the chain's tip)")));
        }
        // the path from the tip up to the base
        let mut path = Vec::new();
        let mut at = tip.clone();
        while at != base {
            let Some(j) = u.joint_to(&at) else {
                return Err(err(
                    String::new(),
                    format!("no serial chain from \"{base}\" to \"{tip}\": \"{tip}\" is not below \"{base}\""),
                ));
            };
            path.push(j);
            at = j.parent.clone();
        }
        path.reverse();
        for j in &path {
            if let Some(what) = unsupported(j.kind) {
                return Err(err(format!("<joint name=\"{}\">", j.name), what.to_owned()));
            }
        }
        let moving: Vec<usize> = (0..path.len()).filter(|&i| moves(path[i])).collect();
        if moving.is_empty() {
            // the default chain stops at the joints it cannot take: name the first
            if let Some(j) = first_unsupported_below(u, &base) {
                let what = unsupported(j.kind).unwrap_or_default();
                return Err(err(
                    format!("<joint name=\"{}\">", j.name),
                    format!("{what}; no revolute chain from \"{base}\""),
                ));
            }
            // or at a mimic joint (it follows another, it is not actuated)
            if let Some(j) = u.joints_from(&tip).find(|j| j.mimic.is_some()) {
                return Err(err(
                    format!("<joint name=\"{}\">", j.name),
                    format!(
                        "a <mimic> joint (it follows {}): the chain's joints are actuated; no revolute chain from \"{base}\" before it",
                        j.mimic.as_deref().unwrap_or_default()
                    ),
                ));
            }
            return Err(err(String::new(), format!("no revolute joint between \"{base}\" and \"{tip}\"")));
        }
        if moving.len() > crate::joints::MAX_JOINTS {
            return Err(err(
                String::new(),
                format!(
                    "{} revolute joints from \"{base}\" to \"{tip}\": the bench carries at most {} (name a shorter chain with --chain BASE,TIP)",
                    moving.len(),
                    crate::joints::MAX_JOINTS
                ),
            ));
        }
        Ok(Chain { base, tip, path, moving })
    }
}

/// The chain's joints, each with its body (its child link and all fixed to it up to the
/// next actuated joint), the joints locked on the way (listed), and the base's turn.
fn chain_joints(u: &Urdf, path: &[&UrdfJoint], moving: &[usize]) -> (Vec<ArmJoint>, Vec<String>, (f64, f64)) {
    let mut frames = Vec::new();
    let mut locked = Vec::new();
    let mut x_tree = Xform::identity();
    for (i, j) in path.iter().enumerate() {
        x_tree = x_tree.then(&j.origin);
        if !moves(j) {
            // fixed, or a mimic joint: the previous joint's body takes it (and lists
            // it); before the first, it is fixed to the base (and listed here)
            if i < moving[0] && j.kind != JointKind::Fixed {
                locked.push(j.name.clone());
            }
            continue;
        }
        // the next revolute joint of the chain bounds this body
        let next = moving.iter().find(|&&m| m > i).map(|&m| path[m].name.as_str());
        let body = body_of(u, &j.child, &Xform::identity(), next, &mut locked);
        // the joint's frame turned so that its axis is z: x_urdf = turn x_new
        let turn = Xform { rot: z_to(&j.axis), r: Vector3::zeros() };
        let back = Xform { rot: turn.rot.transpose(), r: Vector3::zeros() };
        frames.push((j, x_tree.then(&turn), back.inertia_to_parent(&body)));
        // the next joint's frame is placed relative to this one's turned frame
        x_tree = back;
    }
    // each x_tree's rotation is Rz(a) Rx(b) Rz(c): body i's frame turned by the a of
    // joint i + 1 (the base's by the first joint's) leaves Rx(b) and Rz(c + a_next),
    // the second joined to the joint's own Rz(q) as its offset
    let zxz: Vec<_> = frames.iter().map(|(_, x, _)| zxz_angles(&x.rot)).collect();
    let turn_of = |i: usize| zxz.get(i).map_or(0.0, |z| z.0);
    let joints = frames
        .iter()
        .zip(&zxz)
        .enumerate()
        .map(|(i, ((j, x, body), &(_, b, c)))| {
            let (before, after) = (about_z(-turn_of(i)), about_z(-turn_of(i + 1)));
            ArmJoint {
                name: j.name.clone(),
                twist: Twist::of(b.cos(), b.sin()),
                origin_m: before.rot() * x.r,
                offset_rad: c + turn_of(i + 1),
                body: after.inertia_to_parent(body),
                limits: limits_on_chain(j),
                damping_nms: j.damping_nms,
                friction_nm: j.friction_nm,
            }
        })
        .collect();
    let a = turn_of(0);
    (joints, locked, (a.cos(), a.sin()))
}

/// Rz(angle) as a joint transform of no twist and no translation.
fn about_z(angle_rad: f64) -> JointXform {
    JointXform { c: angle_rad.cos(), s: angle_rad.sin(), ..JointXform::default() }
}

/// (a, b, c) with R = Rz(a) Rx(b) Rz(c): a from R's third column, b from its angle with
/// z, c from what Rz(a) Rx(b) leaves, Rx(b)^T Rz(a)^T R (so that an a that rounding
/// decides, where z stays near its line, is made up for in c: the product is R to
/// rounding whatever a is). Of the two signs of b, the one with the smaller |a| + |c|
/// (a chain of twists about x gives a = c = 0).
fn zxz_angles(r: &nalgebra::Matrix3<f64>) -> (f64, f64, f64) {
    let sb = r[(0, 2)].hypot(r[(1, 2)]);
    let solve = |sign: f64| {
        let a = (sign * r[(0, 2)]).atan2(-sign * r[(1, 2)]);
        let b = (sign * sb).atan2(r[(2, 2)]);
        let rest = spatial::axis_angle(&Vector3::x(), -b) * spatial::axis_angle(&Vector3::z(), -a) * r;
        (a, b, rest[(1, 0)].atan2(rest[(0, 0)]))
    };
    let (plus, minus) = (solve(1.0), solve(-1.0));
    if minus.0.abs() + minus.2.abs() < plus.0.abs() + plus.2.abs() { minus } else { plus }
}

/// A rotation taking z to the unit vector `axis` (its columns: a unit vector across the
/// axis, the third one, and the axis): the identity for z itself.
fn z_to(axis: &Vector3<f64>) -> nalgebra::Matrix3<f64> {
    if *axis == Vector3::z() {
        return nalgebra::Matrix3::identity();
    }
    // across the axis: from the coordinate axis least along it
    let k = (0..3).min_by(|&a, &b| axis[a].abs().total_cmp(&axis[b].abs())).unwrap_or(0);
    let x = Vector3::ith(k, 1.0).cross(axis).normalize();
    let y = axis.cross(&x);
    nalgebra::Matrix3::from_columns(&[x, y, *axis])
}

/// The links below `link` (itself first) in depth-first order, file order among
/// siblings, following the joints `follow` takes: each with the joint that leads to it.
/// A loop, not a recursion: a URDF's depth is the file's to choose.
fn preorder<'a>(
    u: &'a Urdf,
    link: &'a str,
    follow: impl Fn(&UrdfJoint) -> bool,
) -> Vec<(&'a str, Option<&'a UrdfJoint>)> {
    let mut order = Vec::new();
    let mut todo = vec![(link, None)];
    while let Some((l, via)) = todo.pop() {
        order.push((l, via));
        let below: Vec<&UrdfJoint> = u.joints_from(l).filter(|j| follow(j)).collect();
        todo.extend(below.into_iter().rev().map(|j| (j.child.as_str(), Some(j))));
    }
    order
}

/// The inertia of `link` and of everything fixed to it, in the frame `at` places `link`
/// in, stopping at the joint named `stop` (the chain's next revolute joint): each link's
/// own inertia plus its children's totals in file order, deepest first.
fn body_of(u: &Urdf, link: &str, at: &Xform, stop: Option<&str>, locked: &mut Vec<String>) -> Inertia {
    let order = preorder(u, link, |j| Some(j.name.as_str()) != stop);
    // each link's frame, from its parent's
    let mut frame: std::collections::HashMap<&str, Xform> = std::collections::HashMap::from([(link, *at)]);
    for &(l, via) in &order {
        if let Some(j) = via {
            if j.kind != JointKind::Fixed {
                locked.push(j.name.clone());
            }
            frame.insert(l, frame[j.parent.as_str()].then(&j.origin));
        }
    }
    let mut total: std::collections::HashMap<&str, Inertia> = std::collections::HashMap::new();
    for &(l, _) in order.iter().rev() {
        let at = frame[l];
        let mut sum = u.link(l).and_then(|k| k.inertia).map_or(Inertia::zero(), |i| at.inertia_to_parent(&i));
        for j in u.joints_from(l).filter(|j| Some(j.name.as_str()) != stop) {
            sum = sum.add(&total[j.child.as_str()]);
        }
        total.insert(l, sum);
    }
    total[link]
}

/// The least inertia a joint may move about its axis, against the arm's largest M_ii
/// (a wrist's 10^-3 of a shoulder's is ordinary; 10^-9 is no physical arm) and in all.
const MIN_INERTIA_SHARE: f64 = 1e-9;
const MIN_INERTIA_KGM2: f64 = 1e-15;

/// A joint of the chain's: revolute, or continuous (a revolute joint without position
/// limits, as many arms' wrists), and actuated (a `<mimic>` joint follows another: it is
/// locked and listed, as the joints off the chain).
fn moves(j: &UrdfJoint) -> bool {
    matches!(j.kind, JointKind::Revolute | JointKind::Continuous) && j.mimic.is_none()
}

/// The joint's limits on the chain: a continuous joint's position is unbounded whatever
/// its `<limit>` says of lower and upper (the URDF specification ignores them there);
/// its effort and velocity stay. None: no `<limit>` (a continuous joint may have none).
fn limits_on_chain(j: &UrdfJoint) -> Option<Limits> {
    match j.kind {
        JointKind::Continuous => {
            j.limits.map(|l| Limits { lower_rad: f64::NEG_INFINITY, upper_rad: f64::INFINITY, ..l })
        }
        _ => j.limits,
    }
}

/// Why a joint of this kind cannot be on the chain (`None`: it can).
fn unsupported(kind: JointKind) -> Option<&'static str> {
    match kind {
        JointKind::Revolute | JointKind::Continuous | JointKind::Fixed => None,
        JointKind::Prismatic => Some("prismatic joints are not supported: the bench's arms have revolute joints"),
        JointKind::Floating | JointKind::Planar => {
            Some("only revolute, continuous and fixed joints can be on the chain")
        }
    }
}

/// The first joint below `link` (depth first, file order) that cannot be on a chain.
fn first_unsupported_below<'a>(u: &'a Urdf, link: &'a str) -> Option<&'a UrdfJoint> {
    preorder(u, link, |_| true).into_iter().filter_map(|(_, via)| via).find(|j| unsupported(j.kind).is_some())
}

/// A joint the chain cannot take (prismatic, planar, floating) reached from `base`
/// through revolute and fixed joints, with a run of at least `chain_joints` revolute
/// joints below it (their names): the arm goes on past it as far as the default chain
/// goes above it, so which is the arm is the user's to say. A gripper's prismatic
/// fingers (nothing revolute below), or a slider with one screw joint at the tip of a
/// longer arm, are not one: they are locked and listed.
fn unsupported_above_joints<'a>(
    u: &'a Urdf,
    base: &'a str,
    chain_joints: usize,
) -> Option<(&'a UrdfJoint, Vec<&'a str>)> {
    let reached = preorder(u, base, |j| moves(j) || j.kind == JointKind::Fixed);
    reached.iter().flat_map(|&(l, _)| u.joints_from(l)).filter(|j| unsupported(j.kind).is_some()).find_map(|j| {
        if longest_run(u, &j.child).0 < chain_joints.max(1) {
            return None;
        }
        let below: Vec<&str> = preorder(u, &j.child, |_| true)
            .into_iter()
            .filter_map(|(_, via)| via)
            .filter(|k| moves(k))
            .map(|k| k.name.as_str())
            .collect();
        Some((j, below))
    })
}

/// The longest chain from `base` through revolute and fixed joints (most revolute
/// joints, then most links; the first in file order on a tie): its revolute joints, its
/// links and its tip.
fn longest_run<'a>(u: &'a Urdf, base: &'a str) -> (usize, usize, &'a str) {
    let order = preorder(u, base, |j| moves(j) || j.kind == JointKind::Fixed);
    // each link's best chain below it (revolute joints, links, tip), deepest first
    let mut best: std::collections::HashMap<&str, (usize, usize, &str)> = std::collections::HashMap::new();
    for &(l, _) in order.iter().rev() {
        let mut b = (0, 0, l);
        for j in u.joints_from(l).filter(|j| moves(j) || j.kind == JointKind::Fixed) {
            let (r, n, tip) = best[j.child.as_str()];
            let cand = (r + usize::from(moves(j)), n + 1, tip);
            if (cand.0, cand.1) > (b.0, b.1) {
                b = cand;
            }
        }
        best.insert(l, b);
    }
    best[base]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::urdf::{MAX_LINKS, ReadOptions};

    const INERTIAL: &str =
        r#"<inertial><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>"#;

    /// A revolute joint from `base` to l0, then fixed joints to l1 .. l{links-2}, the last
    /// link carrying the inertia.
    fn deep(links: usize) -> String {
        let mut s = String::from(r#"<robot name="deep"><link name="base"/>"#);
        s += r#"<joint name="j" type="revolute"><parent link="base"/><child link="l0"/><axis xyz="1 0 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>"#;
        for k in 0..links - 1 {
            let inertial = if k == links - 2 { INERTIAL } else { "" };
            s += &format!(r#"<link name="l{k}">{inertial}</link>"#);
            if k + 1 < links - 1 {
                s += &format!(
                    r#"<joint name="f{k}" type="fixed"><parent link="l{k}"/><child link="l{}"/><origin xyz="0 0 0.001"/></joint>"#,
                    k + 1
                );
            }
        }
        s + "</robot>"
    }

    /// The deepest URDF the reader takes is walked on a test thread's 2 MiB stack (the
    /// chain's walks are loops: recursions once a link overflowed it); one link more is
    /// refused by name.
    #[test]
    fn the_deepest_urdf_read_fits_a_threads_stack_and_one_more_link_is_refused() {
        let file = Path::new("deep.urdf");
        let arm = SerialArm::from_urdf(&Urdf::parse(&deep(MAX_LINKS), file).unwrap(), file, None, None).unwrap();
        assert_eq!((arm.dof(), arm.tip.as_str()), (1, format!("l{}", MAX_LINKS - 2).as_str()));
        // the inertia 4.094 m above the axis x: 0.1 + 1 kg (4.094 m)^2 about it
        let m = arm.mass_matrix(&[0.0])[(0, 0)];
        let r = 0.001 * (MAX_LINKS - 2) as f64;
        assert!((m - (0.1 + r * r)).abs() < 1e-9, "M = {m}");
        let e = Urdf::parse(&deep(MAX_LINKS + 1), file).unwrap_err().to_string();
        assert!(e.contains(&format!("{} links", MAX_LINKS + 1)) && e.contains("deep.urdf"), "{e}");
    }

    /// Elements nested past [`crate::robot::urdf::MAX_URDF_DEPTH`] are refused by line
    /// before the XML parser (20 000 levels, a 200-kB file, overflowed the main thread's
    /// stack in it: an abort, not an error), checked here on a test thread's 2 MiB; at the
    /// limit, with comments, CDATA and self-closing tags about, the file is read.
    #[test]
    fn elements_nested_too_deep_are_refused_before_the_parser() {
        use crate::robot::urdf::MAX_URDF_DEPTH;
        let file = Path::new("nested.urdf");
        let nested = |levels: usize| {
            format!(
                "<robot name=\"x\">\n{}{}</robot>",
                "<a><!-- <b><c> --><![CDATA[<d>]]><e/>".repeat(levels),
                "</a>".repeat(levels)
            )
        };
        // the robot element, MAX_URDF_DEPTH - 2 levels and an empty element in the last:
        // MAX_URDF_DEPTH deep, read
        if let Err(e) = Urdf::parse(&nested(MAX_URDF_DEPTH - 2), file) {
            assert!(!e.to_string().contains("nested more than"), "{e}");
        }
        // `/>` in text or in an attribute value closes nothing; a processing
        // instruction ends at `?>` (each let 200 000 levels through to the parser)
        let tricks = [
            ("<a>/>".repeat(20_000), "</a>".repeat(20_000)),
            (r#"<a x="/>">"#.repeat(20_000), "</a>".repeat(20_000)),
            (format!("<?p > <!-- ?>{}", "<a>".repeat(20_000)), format!("{}-->", "</a>".repeat(20_000))),
        ];
        for (open, close) in tricks {
            let e = Urdf::parse(&format!("<robot name=\"x\">\n{open}{close}</robot>"), file).unwrap_err().to_string();
            assert!(e.contains("nested more than"), "{e}");
        }
        for levels in [MAX_URDF_DEPTH - 1, 20_000] {
            let e = Urdf::parse(&nested(levels), file).unwrap_err().to_string();
            let want = format!("nested more than {MAX_URDF_DEPTH} deep (line 2)");
            assert!(e.contains(&want) && e.contains("nested.urdf"), "{levels}: {e}");
        }
    }

    /// Three links in a row from `base` (l1, l2, l3), joints j1, j2, j3 of the kinds
    /// given (j2's extra XML inside its element), each link carrying an inertia.
    fn three(j2_kind: &str, j2_extra: &str) -> String {
        let joint = |name: &str, kind: &str, parent: &str, child: &str, extra: &str| {
            format!(
                r#"<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/><origin xyz="0 0 0.3"/><axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="10" velocity="1"/>{extra}</joint>"#
            )
        };
        format!(
            r#"<robot name="r"><link name="base"/><link name="l1">{INERTIAL}</link><link name="l2">{INERTIAL}</link><link name="l3">{INERTIAL}</link>{}{}{}</robot>"#,
            joint("j1", "revolute", "base", "l1", ""),
            joint("j2", j2_kind, "l1", "l2", j2_extra),
            joint("j3", "revolute", "l2", "l3", "")
        )
    }

    /// The default chain does not stop silently above a joint it cannot take when the
    /// arm goes on below it (a revolute joint after a prismatic one: both used to be
    /// locked, the trial run on the first joint alone): refused, naming the joint, what
    /// is below and the key; a gripper's prismatic finger at the end stays locked.
    #[test]
    fn a_joint_the_chain_cannot_take_with_the_arm_below_it_is_refused() {
        let file = Path::new("mid.urdf");
        for kind in ["prismatic", "planar", "floating"] {
            let e = SerialArm::from_urdf_text(&three(kind, ""), file, None, None).unwrap_err().to_string();
            assert!(
                e.contains(r#"<joint name="j2">"#) && e.contains("revolute joints j3") && e.contains("arm.chain"),
                "{kind}: {e}"
            );
            // named explicitly above it, the chain is the arm's first joint
            let arm = SerialArm::from_urdf_text(&three(kind, ""), file, Some("base"), Some("l1")).unwrap();
            assert_eq!(arm.joint_names(), ["j1"]);
        }
        // a slider with a screw joint at the tip of the longer arm (PR2's gripper): the
        // arm is the chain above it; slider and screw locked and listed
        let slider = three("revolute", "").replace(
            "</robot>",
            &format!(
                r#"<link name="slide">{INERTIAL}</link><link name="screw">{INERTIAL}</link><joint name="s" type="prismatic"><parent link="l3"/><child link="slide"/><limit lower="0" upper="0.04" effort="10" velocity="1"/></joint><joint name="screw_j" type="continuous"><parent link="slide"/><child link="screw"/></joint></robot>"#
            ),
        );
        let arm = SerialArm::from_urdf_text(&slider, file, None, None).unwrap();
        assert_eq!(arm.joint_names(), ["j1", "j2", "j3"]);
        assert_eq!(arm.locked, ["s", "screw_j"]);
        // a prismatic finger at the tip, nothing below it: locked and listed
        let gripper = three("revolute", "").replace(
            "</robot>",
            &format!(
                r#"<link name="finger">{INERTIAL}</link><joint name="f" type="prismatic"><parent link="l3"/><child link="finger"/><limit lower="0" upper="0.04" effort="10" velocity="1"/></joint></robot>"#
            ),
        );
        let arm = SerialArm::from_urdf_text(&gripper, file, None, None).unwrap();
        assert_eq!(
            (arm.joint_names(), arm.locked.clone()),
            (vec!["j1".into(), "j2".into(), "j3".into()], vec!["f".into()])
        );
    }

    /// A `<mimic>` joint follows another: not one of the chain's actuated joints. The
    /// default chain stops above it (it and what is below locked and listed); on a chain
    /// named through it, it is locked at zero and listed.
    #[test]
    fn a_mimic_joint_is_locked_and_listed() {
        let file = Path::new("mimic.urdf");
        let text = three("revolute", r#"<mimic joint="j1" multiplier="1"/>"#);
        let arm = SerialArm::from_urdf_text(&text, file, None, None).unwrap();
        assert_eq!((arm.joint_names(), arm.locked.clone()), (vec!["j1".into()], vec!["j2".into(), "j3".into()]));
        let named = SerialArm::from_urdf_text(&text, file, Some("base"), Some("l3")).unwrap();
        assert_eq!((named.joint_names(), named.locked.clone()), (vec!["j1".into(), "j3".into()], vec!["j2".into()]));
        // the first joint a mimic one: named through, fixed to the base and listed; by
        // default, refused naming it
        let first = text.replace(r#"<mimic joint="j1" multiplier="1"/>"#, "").replacen(
            r#"<origin xyz="0 0 0.3"/><axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="10" velocity="1"/></joint>"#,
            r#"<origin xyz="0 0 0.3"/><axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="10" velocity="1"/><mimic joint="j3"/></joint>"#,
            1,
        );
        let named = SerialArm::from_urdf_text(&first, file, Some("base"), Some("l3")).unwrap();
        assert_eq!((named.joint_names(), named.locked.clone()), (vec!["j2".into(), "j3".into()], vec!["j1".into()]));
        let e = SerialArm::from_urdf_text(&first, file, None, None).unwrap_err().to_string();
        assert!(e.contains(r#"<joint name="j1">"#) && e.contains("<mimic> joint (it follows j3)"), "{e}");
        // a <mimic> without the joint it follows: refused
        let e = SerialArm::from_urdf_text(&text.replace(r#"joint="j1" "#, ""), file, None, None).unwrap_err();
        assert!(e.to_string().contains("<mimic> without joint="), "{e}");
    }

    /// Principal moments a little off the triangle inequality (a maker's CAD rounding:
    /// pybullet's xArm6, 0.7 %) are read as written and listed; far off, refused.
    #[test]
    fn an_inertia_slightly_off_a_physical_bodys_is_read_and_said() {
        let file = Path::new("inexact.urdf");
        let with_izz = |izz: &str| three("revolute", "").replacen(r#"izz="0.1""#, &format!(r#"izz="{izz}""#), 1);
        let arm = SerialArm::from_urdf_text(&with_izz("0.204"), file, None, None).unwrap();
        assert_eq!(arm.inexact_inertias, ["l1 (2.00 %)"]);
        assert!(SerialArm::from_urdf_text(&with_izz("0.2"), file, None, None).unwrap().inexact_inertias.is_empty());
        let e = SerialArm::from_urdf_text(&with_izz("0.22"), file, None, None).unwrap_err().to_string();
        assert!(e.contains(r#"<link name="l1">"#) && e.contains("by 10.0 %, more than the 5 %"), "{e}");
        assert!(e.contains("`balance_inertia = true` in the scenario's [arm]"), "the refusal names the key: {e}");
    }

    /// `balance_inertia`: a link beyond rounding gets the mean of its principal moments in
    /// each (0.1, 0.1, 0.22 -> 0.14 each), the same arm as a file that says so; links
    /// within rounding stay as written; a physical file reads the same either way.
    #[test]
    fn balance_inertia_gives_each_principal_moment_their_mean() {
        let file = Path::new("balanced.urdf");
        let with_izz = |l1: &str, l2: &str| {
            three("revolute", "").replacen(r#"izz="0.1""#, &format!(r#"izz="{l1}""#), 1).replacen(
                r#"izz="0.1""#,
                &format!(r#"izz="{l2}""#),
                1,
            )
        };
        let read = |text: &str, balance_inertia: bool| {
            let u = Urdf::parse_with(text, file, ReadOptions { balance_inertia }).unwrap();
            SerialArm::from_urdf(&u, file, None, None).unwrap()
        };
        let balanced = read(&with_izz("0.22", "0.204"), true);
        assert_eq!(balanced.balanced_inertias, ["l1 (10.00 %)"]);
        assert_eq!(balanced.inexact_inertias, ["l2 (2.00 %)"]);
        let mean = three("revolute", "")
            .replacen(r#"ixx="0.1""#, r#"ixx="0.14""#, 1)
            .replacen(r#"iyy="0.1""#, r#"iyy="0.14""#, 1)
            .replacen(r#"izz="0.1""#, r#"izz="0.14""#, 1)
            .replacen(r#"izz="0.1""#, r#"izz="0.204""#, 1);
        let written = read(&mean, false);
        for q in [[0.0, 0.0, 0.0], [0.3, -0.7, 1.1]] {
            let (a, b) = (balanced.mass_matrix(&q).to_dmatrix(), written.mass_matrix(&q).to_dmatrix());
            assert!((&a - &b).amax() < 1e-15, "M(q) at {q:?}: {a} against {b}");
        }
        let physical = three("revolute", "");
        assert_eq!(
            read(&physical, true).mass_matrix(&[0.2, 0.4, 0.6]),
            read(&physical, false).mass_matrix(&[0.2, 0.4, 0.6])
        );
        assert!(read(&physical, true).balanced_inertias.is_empty());
    }

    /// A revolute joint's limits in order and within the encoder's reach, each refusal
    /// naming the values as the file gives them; a continuous joint's are ignored.
    #[test]
    fn revolute_limits_out_of_order_or_reach_are_refused() {
        let arm = |kind: &str, lower: &str, upper: &str| {
            format!(
                r#"<robot name="r"><link name="base"/><link name="a">{INERTIAL}</link><joint name="j1" type="{kind}"><parent link="base"/><child link="a"/><axis xyz="0 0 1"/><limit lower="{lower}" upper="{upper}" effort="1" velocity="1"/></joint></robot>"#
            )
        };
        let file = Path::new("limits.urdf");
        let e = Urdf::parse(&arm("revolute", "1", "-1"), file).unwrap_err().to_string();
        assert!(e.contains("limit lower 1 upper -1 effort 1 velocity 1") && !e.contains("Limits {"), "{e}");
        let e = Urdf::parse(&arm("revolute", "-1e308", "1e308"), file).unwrap_err().to_string();
        assert!(e.contains("beyond 1000 turns") && e.contains("continuous"), "{e}");
        assert!(e.len() < 300, "no 300-digit numbers: {e}");
        Urdf::parse(&arm("revolute", "-6283", "6283"), file).unwrap();
        Urdf::parse(&arm("continuous", "-1e308", "1e308"), file).unwrap();
    }

    /// Joints on one axis with a massless link between: M(q) singular, refused at load
    /// rather than in the plant's first forward dynamics.
    #[test]
    fn a_singular_mass_matrix_is_refused_at_load() {
        let urdf = format!(
            r#"<robot name="r"><link name="base"/><link name="a"/><link name="b">{INERTIAL}</link>
            <joint name="j1" type="revolute"><parent link="base"/><child link="a"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
            <joint name="j2" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>"#
        );
        let file = Path::new("coaxial.urdf");
        let e = SerialArm::from_urdf(&Urdf::parse(&urdf, file).unwrap(), file, None, None).unwrap_err().to_string();
        assert!(e.contains("singular") && e.contains("coaxial.urdf"), "{e}");
        // the same with the second axis across the first: a sound arm
        let sound = urdf.replacen(r#"<axis xyz="0 0 1"/>"#, r#"<axis xyz="1 0 0"/>"#, 1);
        SerialArm::from_urdf(&Urdf::parse(&sound, file).unwrap(), file, None, None).unwrap();
    }
}

#[cfg(test)]
mod frame_tests {
    use super::*;
    use nalgebra::Matrix3;

    /// Rz(a) Rx(b) Rz(c) is R to rounding for any R, z near its line or not (a URDF's pi
    /// written as 3.14159265359 leaves sin = 2e-13).
    #[test]
    fn zxz_angles_give_the_rotation_back() {
        let rz = |t: f64| spatial::axis_angle(&Vector3::z(), t);
        let rx = |t: f64| spatial::axis_angle(&Vector3::x(), t);
        let mut cases: Vec<Matrix3<f64>> =
            vec![Matrix3::identity(), rx(std::f64::consts::PI), rx(-std::f64::consts::FRAC_PI_2)];
        for (i, b) in
            [0.0, 1e-300, 1e-13, 2.07e-13, 1e-8, 0.3, 1.5707963267948966, 2.0, 3.14159265359, std::f64::consts::PI]
                .into_iter()
                .enumerate()
        {
            for k in 0..4 {
                let (a, c) = (0.7 * k as f64 - 1.1 + i as f64, -0.4 * k as f64 + 0.2);
                cases.push(rz(a) * rx(b) * rz(c));
                cases.push(spatial::rpy(0.0, b, 0.0) * rz(c));
            }
        }
        for r in cases {
            let (a, b, c) = zxz_angles(&r);
            let back = rz(a) * rx(b) * rz(c);
            assert!((back - r).norm() < 4e-16 * 9.0, "{r} gave ({a}, {b}, {c}): {back}");
        }
        // twists about x alone: no turn about z
        for b in [0.4, -0.4, std::f64::consts::FRAC_PI_2, -std::f64::consts::FRAC_PI_2] {
            let (a, _, c) = zxz_angles(&rx(b));
            assert!(a.abs() + c.abs() < 1e-15, "Rx({b}): a {a} c {c}");
        }
    }
}
