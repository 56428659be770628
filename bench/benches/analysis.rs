//! `hilbench analyze` and the sweep's per-row prediction, against one in-process 10-s
//! trial of the same scenario (the baseline: what a sweep row costs without them); and
//! `analyze` of the 7-joint Panda at 1 kHz against the same baseline.

use criterion::{Criterion, criterion_group, criterion_main};
use hil_analysis::predict::Predictor;
use hil_common::scenario::{Law, Scenario};

fn analysis(c: &mut Criterion) {
    let mut g = c.benchmark_group("analysis");
    g.sample_size(20);
    let s = Scenario::default();
    g.bench_function("trial-10s (baseline)", |b| b.iter(|| hilbench::trial::run(&s)));
    g.bench_function("analyze (three laws)", |b| b.iter(|| hil_analysis::analyze(&s)));
    let p = Predictor::new(&s, Law::PdCompensation).expect("the paper's arm");
    g.bench_function("predictor/new", |b| b.iter(|| Predictor::new(&s, Law::PdCompensation)));
    let mut constant = s.clone();
    constant.link.sensor.netem = "delay 3ms".into();
    g.bench_function("predict/constant delay", |b| b.iter(|| p.predict(&constant)));
    let mut random = s.clone();
    random.link.sensor.netem = "delay 3ms 1ms".into();
    g.bench_function("predict/random delay", |b| b.iter(|| p.predict(&random)));
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/arms/panda.toml");
    let panda = Scenario::from_file(&path).expect("a shipped example");
    g.bench_function("analyze panda 7 joints 1 kHz (three laws)", |b| b.iter(|| hil_analysis::analyze(&panda)));
    g.finish();
}

criterion_group!(benches, analysis);
criterion_main!(benches);
