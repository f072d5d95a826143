//! Steps one CatEnv with random normalised actions over the `robust` preset:
//! `cargo run --release --example step_loop -- 20000` (used for profiling).
use cat_env::ACT_DIM;
use cat_env::{ActionMode, CatEnv, EnvConfig, Randomization};
use rand::{Rng, SeedableRng};

fn main() {
    let steps: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(20_000);
    let cfg = EnvConfig {
        action_mode: ActionMode::Normalized,
        randomization: Randomization::ROBUST,
        ..EnvConfig::default()
    };
    let mut env = CatEnv::new(cfg).expect("default config is valid");
    env.reset(Some(0)).expect("reset");
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    let mut total = 0.0;
    for _ in 0..steps {
        let a: [f32; ACT_DIM] = std::array::from_fn(|_| rng.random_range(-1.0..1.0));
        let s = env.step(&a).expect("finite actions");
        total += s.reward;
        if s.terminated || s.truncated {
            env.reset(None).expect("reset");
        }
    }
    println!("{steps} steps, return sum {total:.3}");
}
