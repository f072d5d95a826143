//! Control steps per second of the Rust `VecEnv` with random normalised
//! actions, for the speed table beside the Python env's
//! (`python/examples/speed.py` runs it):
//! `cargo run --release --example vec_env_speed -- [ENVS] [THREADS] [SECONDS] [PRESET]`.
use cat_env::{ActionMode, EnvConfig, Preset, RobotModel, VecEnv, ACT_DIM};
use rand::{Rng, SeedableRng};
use std::time::Instant;

fn main() {
    let arg = |i: usize, default: &str| std::env::args().nth(i).unwrap_or(default.into());
    let n: usize = arg(1, "64").parse().expect("ENVS: a whole number");
    let threads: usize = arg(2, "2").parse().expect("THREADS: a whole number");
    let seconds: f64 = arg(3, "3").parse().expect("SECONDS: a number");
    let preset = match arg(4, "paper").as_str() {
        "paper" => Preset::Paper,
        "robust" => Preset::Robust,
        p => panic!("PRESET: paper or robust, got {p}"),
    };
    let cfg = EnvConfig::for_preset(preset, RobotModel::paper(), ActionMode::Normalized);
    let mut v = VecEnv::new(cfg, n, threads, 0).expect("a valid config");
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    let batches: Vec<Vec<f32>> = (0..256)
        .map(|_| {
            (0..n * ACT_DIM)
                .map(|_| rng.random_range(-1.0..1.0))
                .collect()
        })
        .collect();
    let (mut steps, start) = (0usize, Instant::now());
    while start.elapsed().as_secs_f64() < seconds {
        v.step(&batches[steps % batches.len()])
            .expect("finite actions");
        steps += 1;
    }
    let rate = (steps * n) as f64 / start.elapsed().as_secs_f64();
    println!("{{\"envs\": {n}, \"threads\": {threads}, \"steps_per_s\": {rate:.0}}}");
}
