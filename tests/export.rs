//! Firmware export, checked with the real compilers: the headers build
//! warning-free for the host and for a Cortex-M4, a host C program replays the
//! table exactly, the C actor matches candle's, and the exported table flies
//! like the policy itself.

use candle_core::{Device, Tensor};
use cat_env::table::{fly_table, Ending};
use cat_env::CatEnv;
use cat_env::{ActionMode, EnvConfig, Preset};
use cat_env::{ACT_DIM, OBS_DIM};
use cat_policies::export::*;
use cat_policies::{LearnedPolicy, Policy};
use cat_train::config::{PpoConfig, RunConfig, TrainConfig};
use cat_train::ppo::Trainer;
use std::path::Path;
use std::process::Command;

/// A policy trained for a few updates (enough to leave the initial weights).
fn policy() -> (LearnedPolicy, Trainer) {
    let cfg = PpoConfig {
        total_steps: 2048,
        num_steps: 256,
        ..PpoConfig::default()
    };
    let run = RunConfig {
        seed: 5,
        train: TrainConfig {
            ppo: cfg,
            ..TrainConfig::default()
        },
        ..RunConfig::paper()
    };
    let mut t = Trainer::new(&run, 1).unwrap();
    for _ in 0..4 {
        t.iterate().unwrap();
    }
    (t.policy().unwrap(), t)
}

fn compile(compiler: &str, args: &[&str], src: &Path, out: &Path) {
    let o = Command::new(compiler)
        .args(args)
        .arg(src)
        .arg("-o")
        .arg(out)
        .output()
        .unwrap_or_else(|e| panic!("{compiler} must be installed (.ci/run installs it): {e}"));
    assert!(
        o.status.success(),
        "{compiler} {args:?} failed:\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(
        o.stderr.is_empty(),
        "{compiler} warned:\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

const HOST: [&str; 6] = [
    "-std=c99",
    "-Wall",
    "-Wextra",
    "-Werror",
    "-pedantic",
    "-O2",
];
const M4: [&str; 9] = [
    "-std=c99",
    "-Wall",
    "-Wextra",
    "-Werror",
    "-pedantic",
    "-mcpu=cortex-m4",
    "-mthumb",
    "-Os",
    "-c",
];

fn flash_bytes(obj: &Path) -> usize {
    let o = Command::new("arm-none-eabi-size")
        .arg("-A")
        .arg(obj)
        .output()
        .expect("arm-none-eabi-size");
    String::from_utf8_lossy(&o.stdout)
        .lines()
        .filter(|l| l.starts_with(".text") || l.starts_with(".rodata"))
        .filter_map(|l| l.split_whitespace().nth(1)?.parse::<usize>().ok())
        .sum()
}

#[test]
fn table_header_compiles_replays_exactly_and_flies_like_the_policy() {
    let (p, _) = policy();
    let (table, summary) = open_loop_table(&p).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let pulse = PulseMapping {
        center_us: 1500.0,
        us_per_rad_s: 30.0,
        min_us: 1000.0,
        max_us: 2000.0,
    };
    let header = table_header_c(&table, 0.02, hashes(&p), Some(&pulse), 2048).unwrap();
    std::fs::write(dir.path().join("cat_table.h"), &header).unwrap();
    let main = dir.path().join("replay.c");
    std::fs::write(
        &main,
        "#include <stdio.h>\n#include \"cat_table.h\"\nint main(void) {\n    uint32_t t;\n    int16_t c[5];\n    for (t = 0; t <= 800; t += 5) {\n        cat_table_command(t, c);\n        printf(\"%u %d %d %d %d %d\\n\", (unsigned)t, c[0], c[1], c[2], c[3], c[4]);\n    }\n    printf(\"pulse %u\\n\", (unsigned)cat_table_pulse_us[0][2]);\n    return (int)cat_table_servo[0] - 2;\n}\n",
    )
    .unwrap();
    let exe = dir.path().join("replay");
    compile("gcc", &HOST, &main, &exe);
    let out = Command::new(&exe).output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    let q = quantized(&table);
    for line in text.lines().filter(|l| !l.starts_with("pulse")) {
        let v: Vec<i64> = line
            .split_whitespace()
            .map(|x| x.parse().unwrap())
            .collect();
        let rust = q
            .command_at(v[0] as f64 / 1000.0 + 1e-9)
            .map(|r| (r * 1000.0).round() as i64);
        assert_eq!(&v[1..], &rust[..], "t = {} ms", v[0]);
    }
    let first_pulse = pulse.pulse_us(to_mrad_s(table.rates[0][2]) as f64 / 1000.0);
    assert!(text.contains(&format!("pulse {first_pulse}")), "{text}");
    // Cortex-M4.
    let lib = dir.path().join("table_m4.c");
    std::fs::write(
        &lib,
        "#include \"cat_table.h\"\nvoid command(uint32_t t, int16_t out[5]);\nvoid command(uint32_t t, int16_t out[5]) { cat_table_command(t, out); }\n",
    )
    .unwrap();
    let obj = dir.path().join("table_m4.o");
    compile("arm-none-eabi-gcc", &M4, &lib, &obj);
    let flash = flash_bytes(&obj);
    println!(
        "open-loop table: {} rows, {flash} bytes of Cortex-M4 flash (text + rodata)",
        table.len()
    );
    assert!(flash > table_flash_bytes(table.len(), false));
    // The exported (quantised) table flies like the policy: the bound is what
    // ±0.5 mrad/s of rounding can do over one flight.
    let (s, _) = fly_table(
        &p.meta.model,
        &cat_env::Release::paper(),
        &q,
        Ending::TouchDown { max_time_s: 1.5 },
        5e-3,
    )
    .unwrap();
    assert!(
        (s.flip_deg - summary.flip_deg).abs() < 0.05,
        "{} vs {}",
        s.flip_deg,
        summary.flip_deg
    );
    assert!((s.tilt_front_deg - summary.tilt_front_deg).abs() < 0.05);
    assert!((s.tilt_back_deg - summary.tilt_back_deg).abs() < 0.05);
}

/// The least range each compared action element must span, against the
/// comparison's 1e-5: the 4-update policy's spans are 0.20 to 0.46.
const SPAN: f32 = 0.15;

#[test]
fn c_actor_matches_candle_on_recorded_observations() {
    let (p, trainer) = policy();
    // Record a few hundred observations along episodes of the robust preset.
    let cfg = EnvConfig::for_preset(Preset::Robust, p.meta.model, ActionMode::ServoRates);
    let mut obs = Vec::new();
    for seed in 0..12 {
        let mut env = CatEnv::new(cfg).unwrap();
        let (mut o, info) = env.reset(Some(seed)).unwrap();
        loop {
            obs.push(o);
            let r = p.servo_rates(0.0, &o, &info.model).map(|v| v as f32);
            let s = env.step(&r).unwrap();
            o = s.obs;
            if s.terminated || s.truncated {
                break;
            }
        }
    }
    assert!(obs.len() > 300, "{}", obs.len());
    // candle's actor on the normalised observations, clipped as the firmware clips.
    let z: Vec<f32> = obs.iter().flat_map(|o| p.normalize(o)).collect();
    let zt = Tensor::from_vec(z, (obs.len(), OBS_DIM), &Device::Cpu).unwrap();
    let candle: Vec<Vec<f32>> = trainer.net.actor_mean(&zt).unwrap().to_vec2().unwrap();
    let dir = tempfile::tempdir().unwrap();
    for int8 in [false, true] {
        let name = if int8 { "net_q8" } else { "net_f32" };
        std::fs::write(
            dir.path().join(format!("{name}.h")),
            network_c(&p, int8, hashes(&p)),
        )
        .unwrap();
        let main = dir.path().join(format!("{name}.c"));
        std::fs::write(
            &main,
            format!("#include <stdio.h>\n#include \"{name}.h\"\nint main(void) {{\n    float o[CAT_NET_OBS_DIM], a[CAT_NET_ACT_DIM];\n    int i;\n    for (;;) {{\n        for (i = 0; i < CAT_NET_OBS_DIM; ++i) {{\n            if (scanf(\"%f\", &o[i]) != 1) {{\n                return 0;\n            }}\n        }}\n        policy_act(o, a);\n        for (i = 0; i < CAT_NET_ACT_DIM; ++i) {{\n            printf(\"%.9g \", a[i]);\n        }}\n        printf(\"\\n\");\n    }}\n}}\n"),
        )
        .unwrap();
        let exe = dir.path().join(name);
        let o = Command::new("gcc")
            .args(HOST)
            .arg(&main)
            .arg("-o")
            .arg(&exe)
            .arg("-lm")
            .output()
            .unwrap();
        assert!(
            o.status.success() && o.stderr.is_empty(),
            "{}",
            String::from_utf8_lossy(&o.stderr)
        );
        let input: String = obs
            .iter()
            .map(|o| o.iter().map(|x| format!("{x:e} ")).collect::<String>() + "\n")
            .collect();
        let mut child = Command::new(&exe)
            .stdin(std::process::Stdio::piped())
            .stdout(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        use std::io::Write;
        child
            .stdin
            .take()
            .unwrap()
            .write_all(input.as_bytes())
            .unwrap();
        let out = child.wait_with_output().unwrap();
        let rows: Vec<Vec<f32>> = String::from_utf8_lossy(&out.stdout)
            .lines()
            .map(|l| l.split_whitespace().map(|x| x.parse().unwrap()).collect())
            .collect();
        assert_eq!(rows.len(), obs.len());
        let reference: Vec<[f32; ACT_DIM]> = if int8 {
            let q = int8_policy(&p);
            obs.iter()
                .map(|o| q.action_mean(o).map(|a| a.clamp(-1.0, 1.0)))
                .collect()
        } else {
            candle
                .iter()
                .map(|r| std::array::from_fn(|j| r[j].clamp(-1.0, 1.0)))
                .collect()
        };
        // The comparison means something only if the actions vary: each
        // element must span a real part of its [−1, 1] range.
        for j in 0..ACT_DIM {
            let (lo, hi) = reference.iter().fold((f32::MAX, f32::MIN), |(lo, hi), r| {
                (lo.min(r[j]), hi.max(r[j]))
            });
            assert!(hi - lo > SPAN, "{name}: action {j} spans only [{lo}, {hi}]");
        }
        let worst = rows
            .iter()
            .zip(&reference)
            .flat_map(|(c, r)| c.iter().zip(r).map(|(a, b)| (a - b).abs()))
            .fold(0f32, f32::max);
        assert!(worst < 1e-5, "{name}: C actor differs by {worst}");
        // Cortex-M4 flash of the network.
        let lib = dir.path().join(format!("{name}_m4.c"));
        std::fs::write(&lib, format!("#include \"{name}.h\"\nvoid act(const float *o, float *a);\nvoid act(const float *o, float *a) {{ policy_act(o, a); }}\n")).unwrap();
        let obj = dir.path().join(format!("{name}_m4.o"));
        compile("arm-none-eabi-gcc", &M4, &lib, &obj);
        println!("{name}: {} bytes of Cortex-M4 flash (text + rodata), worst |C - reference| = {worst:e}", flash_bytes(&obj));
    }
}
