//! One control-law evaluation per law, in f64 and f32.

use criterion::{Criterion, criterion_group, criterion_main};
use hil_common::arm::{ArmModel, ArmParams};
use hil_common::scenario::Law;
use hil_controller::laws::{LawInput, LawParams, torque};
use nalgebra::{RealField, Vector2};
use std::hint::black_box;

fn input<T: RealField + Copy>() -> LawInput<T> {
    let c = |x: f64| -> T { nalgebra::convert(x) };
    LawInput {
        q: Vector2::new(c(0.4), c(-0.9)),
        dq: Vector2::new(c(1.5), c(-2.0)),
        qd_dot: Vector2::new(c(1.6), c(-2.1)),
        qd_ddot: Vector2::new(c(3.0), c(7.0)),
        z: Vector2::new(c(0.01), c(-0.02)),
    }
}

fn bench_law<T: RealField + Copy>(cr: &mut Criterion, name: &str) {
    let model = ArmModel::<T>::new(&ArmParams::PAPER);
    for law in Law::ALL {
        let p = LawParams::<T>::new(law, &law.paper_gains());
        let x = input::<T>();
        cr.bench_function(&format!("law/{}/{name}", law.name()), |b| {
            b.iter(|| torque(black_box(&p), &model, black_box(&x)))
        });
    }
}

fn laws(c: &mut Criterion) {
    bench_law::<f64>(c, "f64");
    bench_law::<f32>(c, "f32");
}

criterion_group!(benches, laws);
criterion_main!(benches);
