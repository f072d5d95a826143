//! The rapier landing: one 0.5 s landing of the paper's schedule after its
//! exact flight, at the default 16 substeps per 1/60 s (480 rapier steps).

use cat_env::flight::DEFAULT_MAX_STEP_S;
use cat_env::landing::{Landing, LandingConfig};
use cat_env::table::{fly_table, Ending};
use cat_env::{Release, RobotModel};
use cat_policies::paper::PaperSchedule;
use criterion::{criterion_group, criterion_main, Criterion};

fn landing(c: &mut Criterion) {
    let table = PaperSchedule::baseline().to_table().unwrap();
    let (_, flight) = fly_table(
        &RobotModel::paper(),
        &Release::paper(),
        &table,
        Ending::DROP,
        DEFAULT_MAX_STEP_S,
    )
    .unwrap();
    c.bench_function("landing_0.5s_paper_16_substeps", |b| {
        b.iter(|| {
            let mut l = Landing::start(&flight, LandingConfig::default()).unwrap();
            l.finish().unwrap()
        })
    });
}

criterion_group!(benches, landing);
criterion_main!(benches);
