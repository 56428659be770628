//! The n-joint rigid-body dynamics from a URDF (RNEA, CRBA, forward dynamics), against
//! the closed form of the paper's two-link arm as the baseline.

use criterion::{Criterion, criterion_group, criterion_main};
use hil_common::arm::{ArmModel, ArmParams};
use hil_common::robot::SerialArm;
use nalgebra::Vector2;
use std::hint::black_box;
use std::path::Path;

fn arm(file: &str) -> SerialArm {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(file);
    SerialArm::from_urdf_file(&path, None, None).expect("a shipped arm")
}

fn dynamics(c: &mut Criterion) {
    let model = ArmModel::<f64>::new(&ArmParams::PAPER);
    let (q, dq, tau) = (Vector2::new(0.3, -0.7), Vector2::new(1.0, -2.0), Vector2::new(10.0, 1.0));
    c.bench_function("dynamics/paper closed form/forward", |b| {
        b.iter(|| model.forward_dynamics(black_box(&q), black_box(&dq), black_box(&tau)))
    });
    for (name, file) in [
        ("paper 2 joints", "assets/arms/paper-two-link.urdf"),
        ("ur5 6 joints", "examples/arms/ur5.urdf"),
        ("panda 7 joints", "examples/arms/panda.urdf"),
    ] {
        let a = arm(file);
        let n = a.dof();
        let q: Vec<f64> = (0..n).map(|k| 0.1 * k as f64 - 0.3).collect();
        let dq: Vec<f64> = (0..n).map(|k| 0.5 - 0.2 * k as f64).collect();
        let tau = vec![1.0; n];
        c.bench_function(&format!("dynamics/{name}/bias (RNEA)"), |b| b.iter(|| a.bias(black_box(&q), black_box(&dq))));
        c.bench_function(&format!("dynamics/{name}/M (CRBA)"), |b| b.iter(|| a.mass_matrix(black_box(&q))));
        c.bench_function(&format!("dynamics/{name}/forward"), |b| {
            b.iter(|| a.forward_dynamics(black_box(&q), black_box(&dq), black_box(&tau)))
        });
        // the PD laws' model terms (eqs. 15, 18): M a + C w + g in three RNEA passes, and
        // as they were computed before, M a + g and C w by their own functions (five)
        let (acc, w) = (vec![0.7; n], vec![-0.4; n]);
        c.bench_function(&format!("dynamics/{name}/M a + C w + g, three passes"), |b| {
            b.iter(|| a.mass_coriolis_gravity(black_box(&q), black_box(&dq), black_box(&acc), black_box(&w)))
        });
        c.bench_function(&format!("dynamics/{name}/M a + C w + g, five passes"), |b| {
            b.iter(|| {
                let mg = a.inverse_dynamics(black_box(&q), &vec![0.0; n], black_box(&acc));
                (mg, a.coriolis_times(black_box(&q), black_box(&dq), black_box(&w)))
            })
        });
    }
}

criterion_group!(benches, dynamics);
criterion_main!(benches);
