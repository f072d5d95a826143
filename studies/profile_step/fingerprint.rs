//! Hashes every bit of the observations, rewards and flight summaries of
//! random-action episodes on three robots, so that a change meant to keep
//! every bit can be checked in seconds:
//! `cargo run --release -p studies --bin flight_fingerprint -- 20000`.
use cat_env::ACT_DIM;
use cat_env::{ActionMode, CatEnv, EnvConfig, Randomization};
use rand::{Rng, SeedableRng};

fn fnv(h: &mut u64, bits: u64) {
    for b in bits.to_le_bytes() {
        *h ^= b as u64;
        *h = h.wrapping_mul(0x100000001b3);
    }
}

fn main() {
    let steps: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(20_000);
    for (name, rnd, model) in [
        ("paper", Randomization::PAPER, cat_env::RobotModel::paper()),
        (
            "robust",
            Randomization::ROBUST,
            cat_env::RobotModel::paper(),
        ),
        (
            "robust_gear",
            Randomization::ROBUST,
            cat_env::RobotModel::with_gear(),
        ),
    ] {
        let cfg = EnvConfig {
            action_mode: ActionMode::Normalized,
            randomization: rnd,
            model,
            ..EnvConfig::default()
        };
        let mut env = CatEnv::new(cfg).expect("config");
        env.reset(Some(0)).expect("reset");
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        let mut h = 0xcbf29ce484222325u64;
        for _ in 0..steps {
            let a: [f32; ACT_DIM] = std::array::from_fn(|_| rng.random_range(-1.0..1.0));
            let s = env.step(&a).expect("finite");
            for o in s.obs.iter() {
                fnv(&mut h, o.to_bits() as u64);
            }
            fnv(&mut h, s.reward.to_bits() as u64);
            if s.terminated || s.truncated {
                let f = env.flight().summary();
                fnv(&mut h, f.flip_deg.to_bits());
                fnv(&mut h, f.energy.total_j().to_bits());
                fnv(&mut h, f.max_angular_momentum.to_bits());
                env.reset(None).expect("reset");
            }
        }
        println!("{name} {h:016x}");
    }
}
