//! `cargo bench --bench ppo`: one PPO update, collection and learning apart,
//! and whole (`update`), at the default sizes (`ppo_update`: 2 envs × 256
//! steps, 10 epochs of 4 minibatches, as `PpoConfig::default()` says) and at
//! the robust recipe's (`ppo_robust`: 16 envs × 256 steps, 5 epochs of 4
//! minibatches of 1024 in 2 shards, 128-wide, with the oracle's tables in
//! the loss), whose whole update sets the robust run's wall time, and the
//! same without the tables (`ppo_robust_alone`, `--no-imitate`). Run from the
//! repository's root, where the recipe's tables are. Environments and
//! learner on 2 threads, candle's own matrix products on one, and the
//! `train` binary's allocator.

use cat_train::config::RunConfig;
use cat_train::demonstrations::Demonstrations;
use cat_train::ppo::Trainer;
use criterion::{criterion_group, criterion_main, Criterion, Throughput};

#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn ppo(c: &mut Criterion) {
    std::env::set_var("RAYON_NUM_THREADS", "1");
    let _ = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build_global();
    let mut alone = RunConfig::robust();
    alone.train.ppo.imitate = None;
    let runs = [
        ("ppo_update", RunConfig::paper(), 20),
        ("ppo_robust", RunConfig::robust(), 10),
        ("ppo_robust_alone", alone, 10),
    ];
    for (name, run, samples) in runs {
        let steps = (run.envs * run.train.ppo.num_steps) as u64;
        let mut t = Trainer::new(&run, 2, Demonstrations::of_run(&run).unwrap()).unwrap();
        let now = t.env_config_now();
        let rollout = t.collect(&now).unwrap();
        let mut group = c.benchmark_group(name);
        group.sample_size(samples);
        group.throughput(Throughput::Elements(steps));
        let collect = format!("collect_{}_envs", run.envs);
        group.bench_function(collect, |b| b.iter(|| t.collect(&now).unwrap()));
        group.bench_function("learn", |b| b.iter(|| t.learn(&rollout).unwrap()));
        group.bench_function("update", |b| b.iter(|| t.iterate().unwrap()));
        group.finish();
    }
}

criterion_group!(benches, ppo);
criterion_main!(benches);
