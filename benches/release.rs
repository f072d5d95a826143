//! `cargo bench --bench release`: CPU time of one 0.65 s free-fall release of the
//! paper's schedule at several RK4 steps, and the flip error of each against a
//! 0.02 ms reference (printed once before the timings).

use cat_env::table::{fly_table, Ending};
use cat_env::{Release, RobotModel};
use cat_policies::PaperSchedule;
use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;

const STEPS_S: [f64; 5] = [10e-3, 5e-3, 2.5e-3, 1e-3, 0.5e-3];

fn release(c: &mut Criterion) {
    let model = RobotModel::paper();
    let table = PaperSchedule::baseline().to_table().unwrap();
    let ending = Ending::FreeFall { time_s: 0.65 };
    let fly = |h: f64| {
        fly_table(&model, &Release::paper(), &table, ending, h)
            .unwrap()
            .0
    };
    let reference = fly(2e-5);
    println!("step_ms  flip_error_deg  energy_rel_error");
    for h in STEPS_S {
        let s = fly(h);
        println!(
            "{:7.2}  {:14.3e}  {:16.3e}",
            h * 1e3,
            (s.flip_deg - reference.flip_deg).abs(),
            ((s.energy.total_j() - reference.energy.total_j()) / reference.energy.total_j()).abs()
        );
    }
    let mut group = c.benchmark_group("release");
    for h in STEPS_S {
        group.bench_function(format!("paper_schedule_0.65s_step_{:.1}ms", h * 1e3), |b| {
            b.iter(|| black_box(fly(black_box(h))))
        });
    }
    group.finish();
}

criterion_group!(benches, release);
criterion_main!(benches);
