//! `cargo bench --bench vec_env`: control steps per second of one CatEnv and of
//! a VecEnv of 64 environments on 2 threads, random normalised actions, 50 Hz,
//! default physics. Criterion prints the throughput in control steps (elements).

use cat_env::ACT_DIM;
use cat_env::{ActionMode, CatEnv, EnvConfig, Randomization, VecEnv};
use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;

fn cfg() -> EnvConfig {
    EnvConfig {
        action_mode: ActionMode::Normalized,
        randomization: Randomization::ROBUST,
        ..EnvConfig::default()
    }
}

fn vec_env(c: &mut Criterion) {
    let mut group = c.benchmark_group("vec_env");
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let actions: Vec<[f32; ACT_DIM]> = (0..4096)
        .map(|_| std::array::from_fn(|_| rng.random_range(-1.0..1.0)))
        .collect();

    group.throughput(Throughput::Elements(1));
    let mut env = CatEnv::new(cfg()).unwrap();
    env.reset(Some(0)).unwrap();
    let mut k = 0;
    group.bench_function("cat_env_1", |b| {
        b.iter(|| {
            k = (k + 1) % actions.len();
            let s = env.step(black_box(&actions[k])).unwrap();
            if s.terminated || s.truncated {
                env.reset(None).unwrap();
            }
            black_box(s.reward)
        })
    });

    let n = 64;
    group.throughput(Throughput::Elements(n as u64));
    let mut v = VecEnv::new(cfg(), n, 2, 0).unwrap();
    let flat: Vec<Vec<f32>> = (0..64)
        .map(|j| {
            (0..n)
                .flat_map(|i| actions[(i * 7 + j) % actions.len()])
                .collect()
        })
        .collect();
    let mut j = 0;
    group.bench_function("vec_env_64_on_2_threads", |b| {
        b.iter(|| {
            j = (j + 1) % flat.len();
            v.step(black_box(&flat[j])).unwrap();
            black_box(v.rewards[0])
        })
    });
    group.finish();
}

criterion_group!(benches, vec_env);
criterion_main!(benches);
