//! One whole 10-s trial (4000 ticks) in process, per law.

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

criterion_group!(benches, trial);
criterion_main!(benches);
