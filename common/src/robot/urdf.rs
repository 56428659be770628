//! Reading a URDF file: links with their inertia, joints with their frames, axes,
//! limits and friction (the URDF XML specification, wiki.ros.org/urdf/XML).
//!
//! Only what dynamics needs is read: `<link>`/`<inertial>` (`<origin>`, `<mass>`,
//! `<inertia>`), `<joint>` (`type`, `<parent>`, `<child>`, `<origin>`, `<axis>`,
//! `<limit>`, `<dynamics>`). Visuals, collisions, transmissions and plugins are
//! ignored. Every number is checked finite; masses and inertias physical.

use super::RobotError;
use super::spatial::{Inertia, Xform, rpy};
use nalgebra::{Matrix3, Vector3};
use std::path::Path;

/// The largest URDF file read (bytes): a robot's URDF is kilobytes to a few megabytes
/// (meshes are separate files); this keeps `--arm /dev/zero` from filling memory.
pub const MAX_URDF_BYTES: u64 = 16 << 20;

/// The most links a URDF may have: a few hundred in the largest robots' files.
pub const MAX_LINKS: usize = 4096;

/// A URDF joint's kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    Revolute,
    Continuous,
    Prismatic,
    Fixed,
    Floating,
    Planar,
}

impl JointKind {
    pub fn name(self) -> &'static str {
        match self {
            JointKind::Revolute => "revolute",
            JointKind::Continuous => "continuous",
            JointKind::Prismatic => "prismatic",
            JointKind::Fixed => "fixed",
            JointKind::Floating => "floating",
            JointKind::Planar => "planar",
        }
    }
}

/// A joint's `<limit>`: position (rad), effort (N m), velocity (rad/s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    pub lower_rad: f64,
    pub upper_rad: f64,
    pub effort_nm: f64,
    pub velocity_rad_s: f64,
}

/// A joint as the file gives it.
#[derive(Debug, Clone, PartialEq)]
pub struct UrdfJoint {
    pub name: String,
    pub kind: JointKind,
    pub parent: String,
    pub child: String,
    /// The child link's frame in the parent's, at zero joint position.
    pub origin: Xform,
    /// The joint axis in the joint (child) frame, unit length.
    pub axis: Vector3<f64>,
    pub limits: Option<Limits>,
    /// `<dynamics damping>` (N m s/rad) and `friction` (N m), 0 when absent.
    pub damping_nms: f64,
    pub friction_nm: f64,
    /// `<mimic joint>`: the joint this one follows (it is not actuated on its own).
    pub mimic: Option<String>,
}

/// A link as the file gives it: its inertia about its own frame's origin, in its frame
/// (`None`: the link has no `<inertial>`).
#[derive(Debug, Clone, PartialEq)]
pub struct UrdfLink {
    pub name: String,
    pub inertia: Option<Inertia>,
    /// How far its principal moments break the triangle inequality (a share, within
    /// [`TRIANGLE_TOLERANCE`], or beyond it where they were balanced); None: a physical
    /// body's.
    pub inexact_by: Option<f64>,
    /// Its principal moments were beyond [`TRIANGLE_TOLERANCE`] and were replaced by their
    /// mean ([`ReadOptions::balance_inertia`]).
    pub balanced: bool,
}

/// How a URDF is read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ReadOptions {
    /// A link whose principal moments break the triangle inequality by more than
    /// [`TRIANGLE_TOLERANCE`] gets the mean of its three moments in each (an isotropic
    /// rotational inertia of the same trace; mass and centre of mass kept), instead of
    /// being refused: MuJoCo's `balanceinertia`. The scenario's `arm.balance_inertia`.
    pub balance_inertia: bool,
}

/// How far a link's principal moments may break the triangle inequality (the largest
/// over the sum of the other two, less one) and still be read, as written and said: the
/// rounding of makers' CAD exports (pybullet's xArm6: 0.7 %). Its spatial inertia is
/// still positive definite, and so M(q); what it lacks is a mass distribution that has it.
pub const TRIANGLE_TOLERANCE: f64 = 0.05;

/// A parsed URDF: its links and joints in file order.
#[derive(Debug, Clone, PartialEq)]
pub struct Urdf {
    pub name: String,
    pub links: Vec<UrdfLink>,
    pub joints: Vec<UrdfJoint>,
    /// `<mesh>` elements (visuals, collisions: `package://` files the bench does not read).
    pub meshes: usize,
}

/// What the reader names when it refuses an element.
fn element(n: &roxmltree::Node) -> String {
    match n.attribute("name") {
        Some(name) => format!("<{} name=\"{name}\">", n.tag_name().name()),
        None => format!("<{}>", n.tag_name().name()),
    }
}

struct Reader<'a> {
    file: &'a Path,
    options: ReadOptions,
}

impl Reader<'_> {
    fn err(&self, at: &str, what: impl Into<String>) -> RobotError {
        RobotError::Urdf { file: self.file.to_path_buf(), element: at.to_owned(), what: what.into() }
    }

    fn numbers<const N: usize>(&self, at: &str, attr: &str, text: &str) -> Result<[f64; N], RobotError> {
        let v: Vec<&str> = text.split_whitespace().collect();
        if v.len() != N {
            return Err(self.err(at, format!("{attr}=\"{text}\": {N} numbers expected")));
        }
        let mut out = [0.0; N];
        for (o, s) in out.iter_mut().zip(&v) {
            *o = s.parse::<f64>().map_err(|_| self.err(at, format!("{attr}=\"{text}\": `{s}` is not a number")))?;
            if !o.is_finite() {
                return Err(self.err(at, format!("{attr}=\"{text}\": not finite")));
            }
        }
        Ok(out)
    }

    fn number(&self, n: &roxmltree::Node, at: &str, attr: &str) -> Result<Option<f64>, RobotError> {
        n.attribute(attr).map(|t| self.numbers::<1>(at, attr, t).map(|[x]| x)).transpose()
    }

    fn required(&self, n: &roxmltree::Node, at: &str, attr: &str) -> Result<f64, RobotError> {
        self.number(n, at, attr)?.ok_or_else(|| self.err(at, format!("<{}> has no `{attr}`", n.tag_name().name())))
    }

    /// An `<origin xyz rpy>` child of `n`, identity when absent.
    fn origin(&self, n: &roxmltree::Node, at: &str) -> Result<Xform, RobotError> {
        let Some(o) = child(n, "origin") else { return Ok(Xform::identity()) };
        let xyz = o.attribute("xyz").map(|t| self.numbers::<3>(at, "origin xyz", t)).transpose()?.unwrap_or([0.0; 3]);
        let [r, p, y] =
            o.attribute("rpy").map(|t| self.numbers::<3>(at, "origin rpy", t)).transpose()?.unwrap_or([0.0; 3]);
        Ok(Xform { rot: rpy(r, p, y), r: Vector3::from(xyz) })
    }

    fn link(&self, n: &roxmltree::Node) -> Result<UrdfLink, RobotError> {
        let at = element(n);
        let name = n.attribute("name").ok_or_else(|| self.err(&at, "a link without a name"))?.to_owned();
        let Some(inertial) = child(n, "inertial") else {
            return Ok(UrdfLink { name, inertia: None, inexact_by: None, balanced: false });
        };
        let frame = self.origin(&inertial, &at)?;
        let mass = child(&inertial, "mass").ok_or_else(|| self.err(&at, "<inertial> without <mass>"))?;
        let m = self.required(&mass, &at, "value")?;
        if m < 0.0 {
            return Err(self.err(&at, format!("mass {m} kg: negative")));
        }
        let i = child(&inertial, "inertia").ok_or_else(|| self.err(&at, "<inertial> without <inertia>"))?;
        let mut v = [0.0; 6];
        for (k, attr) in ["ixx", "ixy", "ixz", "iyy", "iyz", "izz"].iter().enumerate() {
            v[k] = self.required(&i, &at, attr)?;
        }
        let [ixx, ixy, ixz, iyy, iyz, izz] = v;
        let i_frame = Matrix3::new(ixx, ixy, ixz, ixy, iyy, iyz, ixz, iyz, izz);
        // a physical rotational inertia: positive semi-definite, principal moments obeying
        // the triangle inequality (each at most the sum of the other two), this within
        // [`TRIANGLE_TOLERANCE`] (then taken as written, and said)
        let eig = i_frame.symmetric_eigenvalues();
        let tol = 1e-12 * eig.amax().max(1e-300);
        let sum: f64 = eig.iter().sum();
        let moments = format!(
            "inertia (ixx {ixx}, iyy {iyy}, izz {izz}, ixy {ixy}, ixz {ixz}, iyz {iyz}): not a physical body's (principal moments {:.6}, {:.6}, {:.6}",
            eig[0], eig[1], eig[2]
        );
        if eig.iter().any(|&e| !(e >= -tol)) {
            return Err(self.err(&at, format!("{moments}: one is negative); correct the link's <inertia> in the file")));
        }
        let excess = eig.iter().map(|&e| (e - (sum - e)) / (sum - e).max(1e-300)).fold(0.0f64, f64::max);
        let exact = eig.iter().all(|&e| e <= sum - e + tol);
        let balanced = !exact && !(excess <= TRIANGLE_TOLERANCE);
        if balanced && !self.options.balance_inertia {
            return Err(self.err(
                &at,
                format!(
                    "{moments}: one exceeds the sum of the other two by {:.1} %, more than the {} % read as rounding); \
                     correct the link's <inertia> in the file (each principal moment at most the sum of the other two), \
                     or give each principal moment their mean: `balance_inertia = true` in the scenario's [arm] \
                     (`--balance-inertia` of sim, run, analyze and dynamics)",
                    100.0 * excess,
                    TRIANGLE_TOLERANCE * 100.0
                ),
            ));
        }
        let inexact_by = (!exact).then_some(excess);
        let i_com =
            if balanced { Matrix3::identity() * (sum / 3.0) } else { frame.rot * i_frame * frame.rot.transpose() };
        Ok(UrdfLink { name, inertia: Some(Inertia::from_com(m, &frame.r, &i_com)), inexact_by, balanced })
    }

    fn joint(&self, n: &roxmltree::Node) -> Result<UrdfJoint, RobotError> {
        let at = element(n);
        let name = n.attribute("name").ok_or_else(|| self.err(&at, "a joint without a name"))?.to_owned();
        let kind = match n.attribute("type") {
            Some("revolute") => JointKind::Revolute,
            Some("continuous") => JointKind::Continuous,
            Some("prismatic") => JointKind::Prismatic,
            Some("fixed") => JointKind::Fixed,
            Some("floating") => JointKind::Floating,
            Some("planar") => JointKind::Planar,
            Some(t) => return Err(self.err(&at, format!("type \"{t}\": not a URDF joint type"))),
            None => return Err(self.err(&at, "a joint without a type")),
        };
        let link_of = |tag: &str| {
            child(n, tag)
                .and_then(|c| c.attribute("link"))
                .map(str::to_owned)
                .ok_or_else(|| self.err(&at, format!("no <{tag} link=...>")))
        };
        let (parent, child_link) = (link_of("parent")?, link_of("child")?);
        let origin = self.origin(n, &at)?;
        let axis = match child(n, "axis").and_then(|a| a.attribute("xyz")) {
            Some(t) => Vector3::from(self.numbers::<3>(&at, "axis xyz", t)?),
            None => Vector3::x(),
        };
        let norm = axis.norm();
        if kind != JointKind::Fixed && (norm.is_nan() || norm <= 1e-9) {
            return Err(self.err(&at, "axis of zero length"));
        }
        let axis = if norm > 0.0 { axis / norm } else { axis };
        let limits = self.limits(n, &at, kind)?;
        let (mut damping_nms, mut friction_nm) = (0.0, 0.0);
        if let Some(d) = child(n, "dynamics") {
            damping_nms = self.number(&d, &at, "damping")?.unwrap_or(0.0);
            friction_nm = self.number(&d, &at, "friction")?.unwrap_or(0.0);
            if damping_nms < 0.0 || friction_nm < 0.0 {
                return Err(self.err(&at, format!("dynamics damping {damping_nms}, friction {friction_nm}: negative")));
            }
        }
        let mimic = match child(n, "mimic") {
            Some(m) => Some(
                m.attribute("joint")
                    .filter(|j| !j.is_empty())
                    .ok_or_else(|| self.err(&at, "<mimic> without joint=... (URDF: the joint it follows)"))?
                    .to_owned(),
            ),
            None => None,
        };
        Ok(UrdfJoint { name, kind, parent, child: child_link, origin, axis, limits, damping_nms, friction_nm, mimic })
    }

    /// A joint's `<limit>`: lower <= upper, effort and velocity >= 0, a revolute joint's
    /// within [`MAX_REVOLUTE_TURNS`]; required of revolute and prismatic joints.
    fn limits(&self, n: &roxmltree::Node, at: &str, kind: JointKind) -> Result<Option<Limits>, RobotError> {
        Ok(match child(n, "limit") {
            Some(l) => {
                let lim = Limits {
                    lower_rad: self.number(&l, at, "lower")?.unwrap_or(0.0),
                    upper_rad: self.number(&l, at, "upper")?.unwrap_or(0.0),
                    effort_nm: self.required(&l, at, "effort")?,
                    velocity_rad_s: self.required(&l, at, "velocity")?,
                };
                if lim.effort_nm < 0.0 || lim.velocity_rad_s < 0.0 || lim.lower_rad > lim.upper_rad {
                    return Err(self.err(
                        at,
                        format!(
                            "limit lower {} upper {} effort {} velocity {}: effort and velocity must be >= 0, lower \
                             <= upper",
                            lim.lower_rad, lim.upper_rad, lim.effort_nm, lim.velocity_rad_s
                        ),
                    ));
                }
                if kind == JointKind::Revolute && lim.lower_rad.abs().max(lim.upper_rad.abs()) > MAX_REVOLUTE_LIMIT_RAD
                {
                    return Err(self.err(
                        at,
                        format!(
                            "limit lower {:e} upper {:e} rad: beyond {} turns, more than the encoder counts (a \
                             joint that turns without end is type=\"continuous\")",
                            lim.lower_rad, lim.upper_rad, MAX_REVOLUTE_TURNS
                        ),
                    ));
                }
                Some(lim)
            }
            None if kind == JointKind::Revolute || kind == JointKind::Prismatic => {
                return Err(self.err(at, format!("a {} joint needs a <limit> (URDF)", kind.name())));
            }
            None => None,
        })
    }
}

/// The farthest a revolute joint's limit may lie from 0 (turns, and rad): the encoder
/// counts of 1000 turns fit an i32 at the finest resolution the bench takes.
pub const MAX_REVOLUTE_TURNS: f64 = 1000.0;
pub const MAX_REVOLUTE_LIMIT_RAD: f64 = MAX_REVOLUTE_TURNS * std::f64::consts::TAU;

/// How deep a URDF's elements may nest (a URDF is a few levels deep: robot, link,
/// visual, geometry, mesh; a generated one with plugins a few more). Deeper files are
/// refused before the XML parser, whose recursion a document of tens of thousands of
/// levels (a file of a few hundred kB) takes past the thread's stack.
pub const MAX_URDF_DEPTH: usize = 256;

/// The line where `text`'s elements first nest deeper than [`MAX_URDF_DEPTH`], if they
/// do: a tag scanner (start tags less end tags; a start tag read to its `>` outside
/// quotes, self-closing when `/` is right before it; comments, CDATA and processing
/// instructions skipped to their own ends, other declarations to `>`): the nesting the
/// parser would recurse through, `>` and `/>` in text or attribute values not counted.
fn too_deep(text: &str) -> Option<usize> {
    let b = text.as_bytes();
    let (mut depth, mut i) = (0usize, 0usize);
    // every index sliced at is a '<' (ASCII: a char boundary) or the end
    let skip_to = |from: usize, end: &str| text[from..].find(end).map_or(b.len(), |k| from + k + end.len());
    while i < b.len() {
        if b[i] != b'<' {
            i += 1;
            continue;
        }
        let at = &text[i..];
        if at.starts_with("<!--") {
            i = skip_to(i + 4, "-->");
        } else if at.starts_with("<![CDATA[") {
            i = skip_to(i, "]]>");
        } else if at.starts_with("<?") {
            i = skip_to(i + 2, "?>");
        } else if at.starts_with("<!") {
            i = skip_to(i, ">");
        } else if at.starts_with("</") {
            depth = depth.saturating_sub(1);
            i = skip_to(i, ">");
        } else {
            depth += 1;
            if depth > MAX_URDF_DEPTH {
                return Some(text[..i].matches('\n').count() + 1);
            }
            // the tag's own '>', outside its attributes' quotes
            let (mut j, mut quote) = (i + 1, None);
            while j < b.len() {
                match (quote, b[j]) {
                    (None, b'>') => break,
                    (None, q @ (b'"' | b'\'')) => quote = Some(q),
                    (Some(q), c) if c == q => quote = None,
                    _ => {}
                }
                j += 1;
            }
            if j < b.len() && b[j - 1] == b'/' {
                depth -= 1;
            }
            i = j + 1;
        }
    }
    None
}

fn child<'a, 'i>(n: &roxmltree::Node<'a, 'i>, tag: &str) -> Option<roxmltree::Node<'a, 'i>> {
    n.children().find(|c| c.is_element() && c.tag_name().name() == tag)
}

impl Urdf {
    /// Reads and checks the URDF file at `path`.
    pub fn read(path: &Path) -> Result<Urdf, RobotError> {
        Urdf::parse(&Urdf::read_text(path)?, path)
    }

    /// [`Urdf::read`], read as `options` say.
    pub fn read_with(path: &Path, options: ReadOptions) -> Result<Urdf, RobotError> {
        Urdf::parse_with(&Urdf::read_text(path)?, path, options)
    }

    /// The text of the URDF file at `path`, read once and at most [`MAX_URDF_BYTES`] of
    /// it (a pipe, `/dev/stdin` after xacro, reads as a file does; `/dev/zero` stops).
    pub fn read_text(path: &Path) -> Result<String, RobotError> {
        crate::run_folder::read_at_most(path, MAX_URDF_BYTES).map_err(|e| RobotError::Urdf {
            file: path.to_path_buf(),
            element: String::new(),
            what: match e.kind() {
                std::io::ErrorKind::FileTooLarge => format!("{e}: not a URDF the bench reads"),
                _ => e.to_string(),
            },
        })
    }

    /// Parses URDF `text` (elements at most [`MAX_URDF_DEPTH`] deep); `file` names it in
    /// errors.
    pub fn parse(text: &str, file: &Path) -> Result<Urdf, RobotError> {
        Urdf::parse_with(text, file, ReadOptions::default())
    }

    /// [`Urdf::parse`], read as `options` say.
    pub fn parse_with(text: &str, file: &Path, options: ReadOptions) -> Result<Urdf, RobotError> {
        let r = Reader { file, options };
        if let Some(line) = too_deep(text) {
            return Err(r.err(
                "",
                format!("elements nested more than {MAX_URDF_DEPTH} deep (line {line}): not a URDF the bench reads"),
            ));
        }
        let doc = roxmltree::Document::parse(text).map_err(|e| r.err("", format!("not XML: {e}")))?;
        let robot = doc.root_element();
        if robot.tag_name().name() != "robot" {
            return Err(r.err(&element(&robot), "the root element must be <robot>"));
        }
        let mut links = Vec::new();
        let mut joints = Vec::new();
        for n in robot.children().filter(|c| c.is_element()) {
            match n.tag_name().name() {
                "link" => links.push(r.link(&n)?),
                "joint" => joints.push(r.joint(&n)?),
                _ => {}
            }
        }
        let meshes = doc.descendants().filter(|n| n.is_element() && n.tag_name().name() == "mesh").count();
        let u = Urdf { name: robot.attribute("name").unwrap_or_default().to_owned(), links, joints, meshes };
        u.check_tree(&r)?;
        Ok(u)
    }

    /// One root, each link the child of at most one joint, every joint's links declared,
    /// names unique, every link below the root (no cycle off to the side), at most
    /// [`MAX_LINKS`] links.
    fn check_tree(&self, r: &Reader) -> Result<(), RobotError> {
        if self.links.len() > MAX_LINKS {
            return Err(
                r.err("<robot>", format!("{} links: the bench reads URDFs of at most {MAX_LINKS}", self.links.len()))
            );
        }
        let mut seen = std::collections::HashSet::new();
        for l in &self.links {
            if !seen.insert(l.name.as_str()) {
                return Err(r.err(&format!("<link name=\"{}\">", l.name), "a second link of that name"));
            }
        }
        let mut joint_names = std::collections::HashSet::new();
        let mut has_parent = std::collections::HashSet::new();
        for j in &self.joints {
            let at = format!("<joint name=\"{}\">", j.name);
            if !joint_names.insert(j.name.as_str()) {
                return Err(r.err(&at, "a second joint of that name"));
            }
            for l in [&j.parent, &j.child] {
                if !seen.contains(l.as_str()) {
                    return Err(r.err(&at, format!("link \"{l}\" is not declared")));
                }
            }
            if !has_parent.insert(j.child.as_str()) {
                return Err(r.err(&at, format!("link \"{}\" is the child of a second joint: not a tree", j.child)));
            }
        }
        let roots: Vec<&str> = self.links.iter().map(|l| l.name.as_str()).filter(|l| !has_parent.contains(l)).collect();
        match roots.len() {
            1 => {}
            0 if self.links.is_empty() => {
                return Err(r.err("<robot>", "no links: an arm needs at least a base and one link"));
            }
            0 => return Err(r.err("<robot>", "no root link: the joints form a cycle")),
            _ => {
                return Err(
                    r.err("<robot>", format!("{} root links ({}): not one tree", roots.len(), roots.join(", ")))
                );
            }
        }
        // one root and one parent a link still allows a cycle beside the tree: every link
        // must be reached from the root
        let mut children: std::collections::HashMap<&str, Vec<&str>> = std::collections::HashMap::new();
        for j in &self.joints {
            children.entry(j.parent.as_str()).or_default().push(j.child.as_str());
        }
        let mut reached = std::collections::HashSet::from([roots[0]]);
        let mut todo = vec![roots[0]];
        while let Some(l) = todo.pop() {
            for &c in children.get(l).into_iter().flatten() {
                if reached.insert(c) {
                    todo.push(c);
                }
            }
        }
        match self.links.iter().find(|l| !reached.contains(l.name.as_str())) {
            None => Ok(()),
            Some(l) => Err(r.err(
                &format!("<link name=\"{}\">", l.name),
                format!("not below the root link \"{}\": its joints form a cycle", roots[0]),
            )),
        }
    }

    /// The link no joint has as its child.
    pub fn root(&self) -> &str {
        let children: std::collections::HashSet<&str> = self.joints.iter().map(|j| j.child.as_str()).collect();
        self.links.iter().map(|l| l.name.as_str()).find(|l| !children.contains(l)).unwrap_or_default()
    }

    pub fn link(&self, name: &str) -> Option<&UrdfLink> {
        self.links.iter().find(|l| l.name == name)
    }

    /// The joints whose parent is `link`, in file order.
    pub fn joints_from<'a>(&'a self, link: &'a str) -> impl Iterator<Item = &'a UrdfJoint> + 'a {
        self.joints.iter().filter(move |j| j.parent == link)
    }

    /// The joint whose child is `link`.
    pub fn joint_to(&self, link: &str) -> Option<&UrdfJoint> {
        self.joints.iter().find(|j| j.child == link)
    }
}
