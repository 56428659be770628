//! A velocity law of one's own in the loop: PI on the velocity error with gravity
//! compensation, tau = Kv e + Ki z + g(q). Run it as a bench's controller:
//!
//!   cargo build --release --example pi_law
//!   hilbench run --clock lockstep --controller-cmd target/release/examples/pi_law
use hil_common::joints::Joints;
use hil_controller::{ControlLaw, LawTick, role_from_env, serve_law};

struct PiWithGravity {
    kv: [f64; 2],
    ki: [f64; 2],
}

impl ControlLaw for PiWithGravity {
    fn torque(&mut self, x: &LawTick) -> Joints<f64> {
        // g(q) of the paper's arm, section 4 (Table 1: (m1 lc1 + m2 l1) g, m2 lc2 g)
        let (th4, th5) = ((23.90 * 0.091 + 3.88 * 0.45) * 9.8, 3.88 * 0.048 * 9.8);
        let s12 = (x.q_rad[0] + x.q_rad[1]).sin();
        let g = [th4 * x.q_rad[0].sin() + th5 * s12, th5 * s12];
        let e = [0, 1].map(|i| x.qd_dot_rad_s[i] - x.dq_rad_s[i]);
        [0, 1].map(|i| self.kv[i] * e[i] + self.ki[i] * x.z_rad[i] + g[i]).into()
    }
}

fn main() -> std::process::ExitCode {
    let law = PiWithGravity { kv: [63.25, 15.0], ki: [1000.0, 1000.0] };
    match role_from_env().and_then(|role| serve_law(law, &role)) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("pi_law: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
