//! Any serial arm from a URDF: its chain of revolute joints, and its rigid-body
//! dynamics for n joints.
//!
//! - [`urdf`]: the URDF file read and checked (links' inertia, joints' frames, axes,
//!   limits, damping and friction).
//! - [`chain`]: the serial chain from a base link to a tip link ([`SerialArm`]):
//!   fixed joints folded into the frames and inertias, one body per revolute joint.
//! - [`dynamics`]: M(q) by the composite-rigid-body algorithm, the bias
//!   C(q, q') q' + g(q) and inverse dynamics by the recursive Newton-Euler algorithm,
//!   forward dynamics from the two (R. Featherstone, *Rigid Body Dynamics Algorithms*,
//!   Springer 2008, tables 5.1 and 6.2).
//! - [`spatial`]: the 6D algebra under them.
//!
//! The paper's two-link arm in this form is `assets/arms/paper-two-link.urdf`; the
//! bench's closed-form model of it ([`crate::arm`]) stays the one its laws and plant use.

pub mod chain;
pub mod dynamics;
pub mod spatial;
pub mod urdf;

pub use chain::{ArmJoint, SerialArm};
/// The matrix type of M(q) and C(q, q').
pub use nalgebra::DMatrix;

use std::path::PathBuf;

/// The paper's arm as a URDF (Table 1), built into the binaries: `--arm paper`.
pub const PAPER_URDF: &str = include_str!("../../../assets/arms/paper-two-link.urdf");
/// Where [`PAPER_URDF`] is in the repository (it names the arm in errors).
pub const PAPER_URDF_PATH: &str = "assets/arms/paper-two-link.urdf";
/// The name `--arm` takes for the paper's arm.
pub const PAPER_ARM: &str = "paper";

/// Standard gravity (m/s^2): a URDF arm's gravity unless the scenario sets it (and
/// Pinocchio's default, so that its figures and the bench's compare).
pub const STANDARD_GRAVITY_M_S2: f64 = 9.81;

/// Why an arm could not be read.
#[derive(Debug, thiserror::Error)]
pub enum RobotError {
    /// The file, the element, what is wrong with it.
    #[error("{}: {element}{}{what}", file.display(), if element.is_empty() { "" } else { ": " })]
    Urdf { file: PathBuf, element: String, what: String },
    /// A configuration of the wrong length or not finite.
    #[error("{0}")]
    State(String),
}
