//! One plant tick: S = 10 RK4 substeps with Coulomb friction, saturation, encoder.

use criterion::{Criterion, criterion_group, criterion_main};
use hil_common::scenario::Scenario;
use hil_common::wire::Command;
use hil_plant::{Board, BoardConfig};

fn tick(c: &mut Criterion) {
    let s = Scenario::default();
    let mut board = Board::new(BoardConfig::from_scenario(&s).expect("the paper's board"));
    c.bench_function("plant/tick (10 RK4 substeps)", |b| {
        b.iter(|| {
            let k = board.tick();
            board.deliver(Command { seq: k, tick: k, tau_nm: [30.0, 2.0].into() }, board.grid().t_ns(board.tick()));
            board.advance();
            board.latch()
        })
    });
}

criterion_group!(benches, tick);
criterion_main!(benches);
