//! The fixture that the Python package's tests replay: seeded episodes of
//! `CatEnv` with their actions, observations, rewards and outcomes, every
//! number as its bit pattern so that "the same" means bit for bit. This test
//! checks that the committed `python/tests/fixtures/trajectories.json` is what
//! the env gives today; `CATROBOT_BLESS=1 cargo test -p env --test
//! python_fixture` writes it anew (after a deliberate change of the dynamics).

use cat_env::{ActionMode, CatEnv, EnvConfig, Preset, RobotModel, ACT_DIM};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::{json, Value};

const FIXTURE: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../python/tests/fixtures/trajectories.json"
);

fn bits32(x: &[f32]) -> Vec<u32> {
    x.iter().map(|v| v.to_bits()).collect()
}

/// Episodes of `preset` (normalized actions, as the Python env defaults to):
/// the first reset with `seed`, the others continuing its random stream.
fn episodes(preset: Preset, seed: u64, count: usize) -> Value {
    let cfg = EnvConfig::for_preset(preset, RobotModel::paper(), ActionMode::Normalized);
    let mut env = CatEnv::new(cfg).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = Vec::new();
    for k in 0..count {
        let reset_seed = (k == 0).then_some(seed);
        let (obs, _) = env.reset(reset_seed).unwrap();
        let mut steps = Vec::new();
        let mut obs_list = vec![bits32(&obs)];
        loop {
            let a: [f32; ACT_DIM] = std::array::from_fn(|_| rng.random_range(-1.0..1.0));
            let s = env.step(&a).unwrap();
            obs_list.push(bits32(&s.obs));
            steps.push(json!({
                "action": bits32(&a),
                "reward": s.reward.to_bits(),
                "terminated": s.terminated,
                "truncated": s.truncated,
            }));
            if let Some(o) = s.info.outcome {
                out.push(json!({
                    "reset_seed": reset_seed,
                    "observations": obs_list,
                    "steps": steps,
                    "outcome": {
                        "flip_deg": o.flip_deg.to_bits(),
                        "tilt_front_deg": o.tilt_front_deg.to_bits(),
                        "tilt_back_deg": o.tilt_back_deg.to_bits(),
                        "energy_j": o.energy.total_j().to_bits(),
                        "success": o.success,
                        "landing_ready": o.landing_ready,
                    },
                }));
                break;
            }
        }
    }
    json!({ "preset": preset.name(), "episodes": out })
}

fn fixture() -> Value {
    json!({
        "about": "written by env/tests/python_fixture.rs; numbers are IEEE bit patterns (f32 for observations and actions, f64 for rewards and outcomes)",
        "runs": [episodes(Preset::Paper, 7, 1), episodes(Preset::Robust, 11, 3)],
    })
}

#[test]
fn the_python_fixture_is_what_the_env_gives() {
    let now = fixture();
    if std::env::var_os("CATROBOT_BLESS").is_some() {
        std::fs::write(FIXTURE, serde_json::to_string(&now).unwrap() + "\n").unwrap();
        return;
    }
    let text = std::fs::read_to_string(FIXTURE)
        .unwrap_or_else(|e| panic!("{FIXTURE}: {e} (CATROBOT_BLESS=1 writes it)"));
    let committed: Value = serde_json::from_str(&text).unwrap();
    assert!(
        committed == now,
        "{FIXTURE} is not what the env gives today: if the dynamics changed on purpose, \
         write it anew with CATROBOT_BLESS=1"
    );
}
