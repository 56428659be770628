//! One whole 10-s trial in process: the paper's arm (4000 ticks) per law, and URDF arms
//! at 1 kHz (10 000 ticks) against the paper's arm in the same run.

use criterion::{Criterion, criterion_group, criterion_main};
use hil_common::scenario::{Law, Scenario};

fn trial(c: &mut Criterion) {
    let mut g = c.benchmark_group("trial-10s");
    g.sample_size(30);
    for law in Law::ALL {
        let mut s = Scenario::default();
        s.controller.law = law;
        g.bench_function(law.name(), |b| b.iter(|| hilbench::trial::run(&s)));
    }
    g.finish();
}

/// The example's scenario of `file` for 10 s with `substeps` RK4 steps a tick.
fn arm_scenario(file: &str, law: Law, substeps: u32) -> Scenario {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/arms").join(file);
    let mut s = Scenario::from_file(&path).expect("a shipped example");
    s.duration_s = 10.0;
    s.timing.substeps = substeps;
    s.controller.law = law;
    s.validate().expect("valid");
    s
}

fn arm_trial(c: &mut Criterion) {
    let mut g = c.benchmark_group("trial-10s-arms");
    g.sample_size(10);
    let paper = Scenario::default();
    g.bench_function("paper 2 joints 400 Hz (baseline)", |b| b.iter(|| hilbench::trial::run(&paper)));
    for (file, law, substeps) in [
        ("panda.toml", Law::InverseDynamics, 4),
        ("panda.toml", Law::InverseDynamics, 1),
        ("panda.toml", Law::PdPlus, 1),
        ("ur5.toml", Law::PdPlus, 1),
    ] {
        let s = arm_scenario(file, law, substeps);
        let name = format!("{file} {} 1 kHz {substeps} substeps", law.name());
        g.bench_function(name, |b| b.iter(|| hilbench::trial::run(&s)));
    }
    g.finish();
}

criterion_group!(benches, trial, arm_trial);
criterion_main!(benches);
