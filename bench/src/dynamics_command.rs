//! `hilbench dynamics`: an arm's rigid-body dynamics at one state, for checks against
//! another library (Pinocchio, Drake) and for a first look at a URDF.
//!
//! Inputs: the arm (a URDF file or `paper`), the chain, q and q'. Output: the joints,
//! M(q), the bias C(q, q') q' + g(q), C(q, q') and g(q), as text or JSON.

use hil_common::exit::BadInput;
use hil_common::robot::urdf::{ReadOptions, Urdf};
use hil_common::robot::{PAPER_ARM, PAPER_URDF_PATH, SerialArm};
use serde::Serialize;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct DynamicsArgs {
    /// The arm: a URDF file, or `paper` (the paper's two-link arm, assets/arms/paper-two-link.urdf, with the paper's gravity 9.8 m/s^2)
    #[arg(long, value_name = "FILE.urdf|paper")]
    pub arm: String,
    /// The serial chain's base and tip links (default: the URDF's root, and the end of its longest chain of revolute joints)
    #[arg(long, value_name = "BASE,TIP", value_parser = crate::scenario_args::chain)]
    pub chain: Option<(String, String)>,
    /// A link whose principal moments break the triangle inequality beyond rounding (5 %) gets their mean in each instead of being refused (a scenario's `arm.balance_inertia`)
    #[arg(long)]
    pub balance_inertia: bool,
    /// Joint positions (rad), one per joint of the chain; default all 0
    #[arg(long, value_name = "Q1,Q2,..", allow_hyphen_values = true)]
    pub q: Option<String>,
    /// Joint velocities (rad/s); default all 0
    #[arg(long, value_name = "DQ1,DQ2,..", allow_hyphen_values = true)]
    pub dq: Option<String>,
    /// Joint torques (N m): also print the forward dynamics q'' = M^-1 (tau - C q' - g)
    #[arg(long, value_name = "T1,T2,..", allow_hyphen_values = true)]
    pub tau: Option<String>,
    /// Gravity (m/s^2) along the base's -z [default: 9.81, the paper's 9.8 for `paper`]
    #[arg(long, value_name = "G", allow_hyphen_values = true)]
    pub gravity_m_s2: Option<f64>,
    /// Print JSON: {"joints", "mass_matrix", "bias", "gravity", ...}
    #[arg(long)]
    pub json: bool,
}

/// The largest gravity `--gravity-m-s2` takes (m/s^2), either way along z: a scenario's
/// `arm.g_m_s2` bound.
pub const MAX_GRAVITY_M_S2: f64 = 1e3;

/// What `hilbench dynamics` prints.
#[derive(Debug, Serialize)]
pub struct DynamicsReport {
    pub arm: String,
    pub file: PathBuf,
    pub base: String,
    pub tip: String,
    pub joints: Vec<String>,
    /// Joints off the chain or past its tip, held at zero.
    pub locked: Vec<String>,
    /// Links given the mean of their principal moments (`--balance-inertia`).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub balanced_inertias: Vec<String>,
    pub gravity_m_s2: f64,
    pub q_rad: Vec<f64>,
    pub dq_rad_s: Vec<f64>,
    /// M(q) (kg m^2), row by row.
    pub mass_matrix: Vec<Vec<f64>>,
    /// C(q, q') q' + g(q) (N m).
    pub bias: Vec<f64>,
    /// C(q, q') (N m s/rad), row by row: the Christoffel C of eq. (8) (M' - 2C skew).
    pub coriolis_matrix: Vec<Vec<f64>>,
    /// g(q) (N m).
    pub gravity: Vec<f64>,
    /// With `--tau`: q'' (rad/s^2) for that torque, no friction.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tau_nm: Option<Vec<f64>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub forward_dynamics: Option<Vec<f64>>,
}

/// The arm `arm` names (a URDF file or [`PAPER_ARM`]) with its chain, and the gravity
/// it takes by default.
pub fn load_arm(
    arm: &str,
    chain: Option<&(String, String)>,
    options: ReadOptions,
) -> anyhow::Result<(SerialArm, PathBuf, f64)> {
    let (base, tip) = (chain.map(|c| c.0.as_str()), chain.map(|c| c.1.as_str()));
    let bad = |e: hil_common::robot::RobotError| anyhow::Error::from(BadInput(e.to_string()));
    if arm == PAPER_ARM {
        if options.balance_inertia {
            return Err(BadInput(
                "--balance-inertia is about a URDF's links: the paper's arm has none to balance".into(),
            )
            .into());
        }
        let g = hil_common::arm::ArmParams::PAPER.g_m_s2;
        return Ok((SerialArm::paper(base, tip).map_err(bad)?, PathBuf::from(PAPER_URDF_PATH), g));
    }
    let file = PathBuf::from(arm);
    if !file.exists() {
        return Err(BadInput(format!("--arm {arm}: no such file (a URDF file, or `{PAPER_ARM}`)")).into());
    }
    let a = Urdf::read_with(&file, options).and_then(|u| SerialArm::from_urdf(&u, &file, base, tip)).map_err(bad)?;
    Ok((a, file, hil_common::robot::STANDARD_GRAVITY_M_S2))
}

/// A comma-separated joint vector of `n` values (all 0 when absent).
fn joint_vector(flag: &str, text: Option<&str>, n: usize) -> anyhow::Result<Vec<f64>> {
    let Some(text) = text else { return Ok(vec![0.0; n]) };
    let v: Vec<f64> = text
        .split(',')
        .map(|s| s.trim().parse::<f64>().ok().filter(|x| x.is_finite()))
        .collect::<Option<_>>()
        .ok_or_else(|| BadInput(format!("{flag} {text}: comma-separated finite numbers expected")))?;
    anyhow::ensure!(v.len() == n, BadInput(format!("{flag} {text}: {} values for an arm of {n} joints", v.len())));
    Ok(v)
}

/// A matrix row by row.
fn rows(m: &hil_common::robot::DMatrix<f64>) -> Vec<Vec<f64>> {
    m.row_iter().map(|r| r.iter().copied().collect()).collect()
}

/// `hilbench dynamics`.
pub fn dynamics(args: &DynamicsArgs) -> anyhow::Result<DynamicsReport> {
    let options = ReadOptions { balance_inertia: args.balance_inertia };
    let (mut arm, file, g) = load_arm(&args.arm, args.chain.as_ref(), options)?;
    let g = args.gravity_m_s2.unwrap_or(g);
    anyhow::ensure!(
        g.is_finite() && g.abs() <= MAX_GRAVITY_M_S2,
        BadInput(format!("--gravity-m-s2 {g}: finite and at most {MAX_GRAVITY_M_S2} m/s^2 either way expected"))
    );
    arm.set_gravity(g);
    let n = arm.dof();
    let q = joint_vector("--q", args.q.as_deref(), n)?;
    let dq = joint_vector("--dq", args.dq.as_deref(), n)?;
    let m = arm.inertia(&q)?;
    let c = arm.coriolis_matrix(&q, &dq)?;
    let tau = args.tau.as_deref().map(|t| joint_vector("--tau", Some(t), n)).transpose()?;
    let forward_dynamics = tau.as_ref().map(|t| arm.forward_dynamics(&q, &dq, t).map(|a| a.to_vec())).transpose()?;
    let (bias, gravity) = (arm.bias(&q, &dq)?.to_vec(), arm.gravity(&q)?.to_vec());
    // a state so large that a figure overflows f64 has no answer to print (JSON would
    // show it as null)
    let overflowed = [("M(q)", m.iter().all(|x| x.is_finite())), ("C(q, q')", c.iter().all(|x| x.is_finite()))]
        .into_iter()
        .chain([("the bias", &bias), ("g(q)", &gravity)].map(|(name, v)| (name, v.iter().all(|x| x.is_finite()))))
        .chain(forward_dynamics.iter().map(|v| ("q''", v.iter().all(|x| x.is_finite()))))
        .filter(|(_, finite)| !finite)
        .map(|(name, _)| name)
        .collect::<Vec<_>>();
    anyhow::ensure!(
        overflowed.is_empty(),
        BadInput(format!(
            "{}: not finite at this state (--q, --dq, --tau or --gravity-m-s2 too large for floating point)",
            overflowed.join(", ")
        ))
    );
    Ok(DynamicsReport {
        bias,
        gravity,
        tau_nm: tau,
        forward_dynamics,
        arm: arm.name.clone(),
        file,
        base: arm.base.clone(),
        tip: arm.tip.clone(),
        joints: arm.joint_names(),
        locked: arm.locked.clone(),
        balanced_inertias: arm.balanced_inertias.clone(),
        gravity_m_s2: g,
        mass_matrix: rows(&m),
        coriolis_matrix: rows(&c),
        q_rad: q,
        dq_rad_s: dq,
    })
}

impl DynamicsReport {
    pub fn to_text(&self) -> String {
        let mut s = format!(
            "arm {} ({}), chain {} -> {}, {} joints, gravity {} m/s^2 along the base's -z\n",
            self.arm,
            self.file.display(),
            self.base,
            self.tip,
            self.joints.len(),
            self.gravity_m_s2
        );
        if !self.locked.is_empty() {
            s += &format!("locked at zero (off the chain): {}\n", self.locked.join(", "));
        }
        s += "\n| joint | q (rad) | q' (rad/s) | C q' + g (N m) | g (N m) |\n|---|---|---|---|---|\n";
        for (k, j) in self.joints.iter().enumerate() {
            s += &format!(
                "| {j} | {} | {} | {:.6} | {:.6} |\n",
                self.q_rad[k], self.dq_rad_s[k], self.bias[k], self.gravity[k]
            );
        }
        if let (Some(tau), Some(ddq)) = (&self.tau_nm, &self.forward_dynamics) {
            s += &format!("\ntau {tau:?} N m: q'' = {ddq:?} rad/s^2 (no friction)\n");
        }
        s += "\nM(q) (kg m^2):\n";
        for row in &self.mass_matrix {
            s += &row.iter().map(|x| format!("{x:>12.6}")).collect::<Vec<_>>().join(" ");
            s += "\n";
        }
        s
    }
}
