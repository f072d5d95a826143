//! `cargo bench --bench ppo`: one PPO update at the default sizes (2 envs ×
//! 256 steps, 10 epochs of 4 minibatches... as `PpoConfig::default()` says),
//! collection and learning apart. Environments on 2 threads, candle on one.

use cat_train::config::RunConfig;
use cat_train::ppo::Trainer;
use criterion::{criterion_group, criterion_main, Criterion, Throughput};

fn ppo(c: &mut Criterion) {
    std::env::set_var("RAYON_NUM_THREADS", "1");
    let _ = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build_global();
    let run = RunConfig::paper();
    let steps = (run.envs * run.train.ppo.num_steps) as u64;
    let mut t = Trainer::new(&run, 2).unwrap();
    let now = t.env_config_now();
    let rollout = t.collect(&now).unwrap();
    let mut group = c.benchmark_group("ppo_update");
    group.sample_size(20);
    group.throughput(Throughput::Elements(steps));
    group.bench_function("collect_2_envs", |b| b.iter(|| t.collect(&now).unwrap()));
    group.bench_function("learn", |b| b.iter(|| t.learn(&rollout).unwrap()));
    group.finish();
}

criterion_group!(benches, ppo);
criterion_main!(benches);
