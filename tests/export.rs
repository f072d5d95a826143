//! Firmware export, checked with the real compilers: the headers build
//! warning-free for the host and for a Cortex-M4, a host C program replays the
//! table exactly, the C actor matches candle's, and the exported table flies
//! like the policy itself.

use candle_core::{Device, Tensor};
use cat_env::table::{fly_table, Ending};
use cat_env::CatEnv;
use cat_env::{ActionMode, EnvConfig, Preset};
use cat_env::{ACT_DIM, OBS_DIM, OBS_NAMES, OBS_RELEASE_SIDE};
use cat_policies::export::*;
use cat_policies::{LearnedPolicy, Policy};
use cat_train::config::{ActorInputs, PpoConfig, RunConfig, TrainConfig};
use cat_train::ppo::Trainer;
use std::path::Path;
use std::process::Command;

/// A policy on the robot's own sensors, trained for a few updates (enough
/// to leave the initial weights); `canonical`: one that flies every release
/// as one of side +1.
fn policy_of(canonical: bool) -> (LearnedPolicy, Trainer) {
    let cfg = PpoConfig {
        total_steps: 2048,
        num_steps: 256,
        actor_inputs: ActorInputs::Onboard,
        canonical_side: canonical,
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
    let mut t = Trainer::new(&run, 1, None).unwrap();
    for _ in 0..4 {
        t.iterate().unwrap();
    }
    (t.policy().unwrap(), t)
}

/// The robust recipe's kind of policy: canonical.
fn policy() -> (LearnedPolicy, Trainer) {
    policy_of(true)
}

/// candle's actor on the observations, its actions in the robot's frame
/// (mirrored back on a canonical policy's side −1).
fn candle_actions(
    p: &LearnedPolicy,
    trainer: &Trainer,
    obs: &[[f32; OBS_DIM]],
) -> Vec<[f32; ACT_DIM]> {
    let z: Vec<f32> = obs.iter().flat_map(|o| p.actor_input(o)).collect();
    let zt = Tensor::from_vec(z, (obs.len(), p.actor_in.len()), &Device::Cpu).unwrap();
    let rows: Vec<Vec<f32>> = trainer.net.actor_mean(&zt).unwrap().to_vec2().unwrap();
    rows.iter()
        .zip(obs)
        .map(|(r, o)| {
            let sign = p.canonical(o).1;
            std::array::from_fn(|j| sign[j] * r[j])
        })
        .collect()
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

/// The actor's raw inputs in an observation: what the firmware hands `policy_act`.
fn actor_inputs(p: &LearnedPolicy, o: &[f32; OBS_DIM]) -> Vec<f32> {
    p.firmware_inputs().iter().map(|&i| o[i]).collect()
}

/// A few hundred observations along episodes of the robust preset, flown by `p`.
fn recorded_observations(p: &LearnedPolicy) -> Vec<[f32; OBS_DIM]> {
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
    obs
}

/// The least range each compared action element must span, against the
/// comparison's 1e-5: the 4-update policy's spans are 0.20 to 0.46.
const SPAN: f32 = 0.15;

#[test]
fn c_actor_matches_candle_on_recorded_observations() {
    for canonical in [false, true] {
        c_actor_matches_candle(canonical);
    }
}

fn c_actor_matches_candle(canonical: bool) {
    let (p, trainer) = policy_of(canonical);
    let obs = recorded_observations(&p);
    assert!(obs.len() > 300, "{}", obs.len());
    // Both sides are flown, so a canonical actor's mirroring is exercised.
    let sides = obs.iter().filter(|o| o[OBS_RELEASE_SIDE] < 0.0).count();
    assert!(
        sides > 50 && obs.len() - sides > 50,
        "{sides} of {}",
        obs.len()
    );
    // candle's actor on the normalised observations, clipped as the firmware clips.
    assert!(p.is_onboard());
    let candle = candle_actions(&p, &trainer, &obs);
    let dir = tempfile::tempdir().unwrap();
    for int8 in [false, true] {
        let name = if int8 { "net_q8" } else { "net_f32" };
        let header = network_c(&p, int8, hashes(&p));
        // The header documents its input vector element by element, units and tags.
        let firmware = p.firmware_inputs();
        assert_eq!(firmware.len(), p.actor_in.len() + usize::from(canonical));
        for (k, &j) in firmware.iter().enumerate() {
            let line = format!("obs[{k:2}] (element {j:2}) {}", OBS_NAMES[j]);
            assert!(header.contains(&line), "{line}");
        }
        assert_eq!(header.contains("cat_net_mirror_act"), canonical);
        let inputs = header.lines().filter(|l| l.starts_with(" *   obs["));
        assert_eq!(inputs.clone().count(), firmware.len());
        assert!(inputs.clone().all(|l| !l.ends_with("[privileged]")));
        std::fs::write(dir.path().join(format!("{name}.h")), header).unwrap();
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
            .map(|o| {
                actor_inputs(&p, o)
                    .iter()
                    .map(|x| format!("{x:e} "))
                    .collect::<String>()
                    + "\n"
            })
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
                .map(|r| r.map(|a| a.clamp(-1.0, 1.0)))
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

/// The Cortex-M4F build of the QEMU programs (`tests/qemu/`).
const M4F: [&str; 9] = [
    "-mcpu=cortex-m4",
    "-mthumb",
    "-mfloat-abi=hard",
    "-mfpu=fpv4-sp-d16",
    "-O2",
    "-std=c99",
    "-Wall",
    "-Wextra",
    "-Werror",
];

/// Build `tests/qemu/main.c` with the actor header `net` and the observation
/// header `obs` (in `dir`) for QEMU's netduinoplus2, with extra `defines`.
fn qemu_program(dir: &Path, net: &str, defines: &[String], elf: &Path) {
    let q = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/qemu");
    let o = Command::new("arm-none-eabi-gcc")
        .args(M4F)
        .arg(format!("-DNET_HEADER=\"{net}\""))
        .arg("-DOBS_HEADER=\"obs.h\"")
        .args(defines)
        .arg("-I")
        .arg(dir)
        .arg(q.join("main.c"))
        .arg(q.join("startup.c"))
        .arg("-T")
        .arg(q.join("netduinoplus2.ld"))
        .args(["-nostartfiles", "--specs=rdimon.specs", "-lm", "-o"])
        .arg(elf)
        .output()
        .expect("arm-none-eabi-gcc must be installed (.ci/run installs it)");
    assert!(
        o.status.success() && o.stderr.is_empty(),
        "arm-none-eabi-gcc: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// Run `elf` on QEMU's netduinoplus2 (an STM32F405), its output through
/// semihosting; with `count`, one instruction a translation block and each
/// block logged, and the count of executed instructions returned too.
fn qemu_run(elf: &Path, count: bool) -> (String, usize) {
    let log = elf.with_extension("log");
    let mut cmd = Command::new("qemu-system-arm");
    cmd.args(["-M", "netduinoplus2", "-nographic", "-monitor", "none"])
        .args(["-semihosting-config", "enable=on,target=native"])
        .arg("-kernel")
        .arg(elf);
    if count {
        cmd.args(["-singlestep", "-d", "exec,nochain", "-D"])
            .arg(&log);
    }
    let o = cmd
        .output()
        .expect("qemu-system-arm must be installed (.ci/run installs it)");
    assert!(
        o.status.success(),
        "qemu-system-arm: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let executed = match count {
        true => std::fs::read_to_string(&log)
            .unwrap()
            .lines()
            .filter(|l| l.starts_with("Trace"))
            .count(),
        false => 0,
    };
    (String::from_utf8_lossy(&o.stdout).into_owned(), executed)
}

#[test]
fn c_actors_run_on_the_robots_processor_in_qemu() {
    let (p, trainer) = policy();
    let obs = recorded_observations(&p);
    let dir = tempfile::tempdir().unwrap();
    let mut header = format!(
        "#define CAT_OBS_COUNT {}\nstatic const float cat_obs[CAT_OBS_COUNT][{}] = {{\n",
        obs.len(),
        p.firmware_inputs().len()
    );
    for o in &obs {
        let row: Vec<String> = actor_inputs(&p, o)
            .iter()
            .map(|x| format!("{x:e}f"))
            .collect();
        header += &format!("{{{}}},\n", row.join(", "));
    }
    std::fs::write(dir.path().join("obs.h"), header + "};\n").unwrap();
    let candle = candle_actions(&p, &trainer, &obs);
    let q8 = int8_policy(&p);
    for int8 in [false, true] {
        let name = if int8 { "net_q8.h" } else { "net_f32.h" };
        std::fs::write(dir.path().join(name), network_c(&p, int8, hashes(&p))).unwrap();
        let elf = dir.path().join(format!("{name}.elf"));
        qemu_program(dir.path(), name, &[], &elf);
        let (out, _) = qemu_run(&elf, false);
        let rows: Vec<Vec<f32>> = out
            .lines()
            .map(|l| l.split_whitespace().map(|x| x.parse().unwrap()).collect())
            .collect();
        assert_eq!(rows.len(), obs.len(), "{out}");
        let worst = rows
            .iter()
            .zip(&obs)
            .zip(&candle)
            .flat_map(|((c, o), cand)| {
                let r: [f32; ACT_DIM] = match int8 {
                    true => q8.action_mean(o),
                    false => *cand,
                };
                c.iter()
                    .zip(r)
                    .map(|(a, b)| (a - b.clamp(-1.0, 1.0)).abs())
                    .collect::<Vec<_>>()
            })
            .fold(0f32, f32::max);
        assert!(worst < 1e-5, "{name} on the STM32F405 differs by {worst}");
        // Instructions of one policy_act (with its loop's few): programs
        // that call it 1, 2 and 11 times, on the same observation.
        let counts: Vec<usize> = [1, 2, 11]
            .into_iter()
            .map(|calls| {
                let e = dir.path().join(format!("{name}.{calls}.elf"));
                qemu_program(dir.path(), name, &[format!("-DCALLS={calls}")], &e);
                qemu_run(&e, true).1
            })
            .collect();
        let per_call = (counts[2] - counts[0]) / 10;
        let second = counts[1] - counts[0];
        assert!(second.abs_diff(per_call) * 100 < per_call, "{counts:?}");
        let size = Command::new("arm-none-eabi-size")
            .arg(&elf)
            .output()
            .unwrap();
        let line = String::from_utf8_lossy(&size.stdout)
            .lines()
            .nth(1)
            .unwrap()
            .to_string();
        let v: Vec<usize> = line
            .split_whitespace()
            .take(3)
            .map(|x| x.parse().unwrap())
            .collect();
        println!(
            "{name} on the STM32F405 (QEMU netduinoplus2): worst |a - Rust| = {worst:e}; \
             {per_call} instructions a policy_act ({:.2} ms at 168 MHz and 1 instruction a cycle, \
             of the 20 ms control period); program flash {} B, static RAM {} B (text + data, data + bss; \
             with the recorded observations and newlib's printf)",
            per_call as f64 / 168e3,
            v[0] + v[1],
            v[1] + v[2]
        );
    }
}

/// The header's release momentum (the start of the firmware's angular
/// momentum estimate) is the Rust sensors' own, on recorded releases.
#[test]
fn the_c_release_momentum_is_the_estimate_at_release() {
    use cat_env::{spaces::OBS_GYRO, OBS_MOMENTUM_ESTIMATE};
    let (p, _) = policy();
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("net.h"), network_c(&p, false, hashes(&p))).unwrap();
    let cfg = EnvConfig::for_preset(Preset::Robust, p.meta.model, ActionMode::ServoRates);
    let mut env = CatEnv::new(cfg).unwrap();
    let mut calls = String::new();
    let mut want = Vec::new();
    for seed in 0..20 {
        let (o, _) = env.reset(Some(seed)).unwrap();
        let g = &o[OBS_GYRO..OBS_GYRO + 3];
        calls += &format!(
            "    {{ const float g[3] = {{{:e}f, {:e}f, {:e}f}}; cat_release_momentum(g, l); printf(\"%.9g %.9g %.9g\\n\", l[0], l[1], l[2]); }}\n",
            g[0], g[1], g[2]
        );
        want.push(o[OBS_MOMENTUM_ESTIMATE..OBS_MOMENTUM_ESTIMATE + 3].to_vec());
    }
    let main = dir.path().join("main.c");
    std::fs::write(
        &main,
        format!("#include <stdio.h>\n#include \"net.h\"\nint main(void) {{\n    float l[3];\n    (void)policy_act;\n{calls}    return 0;\n}}\n"),
    )
    .unwrap();
    let exe = dir.path().join("main");
    compile("gcc", &HOST, &main, &exe);
    let out = Command::new(&exe).output().unwrap();
    let rows: Vec<Vec<f32>> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| l.split_whitespace().map(|x| x.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), want.len());
    let mut spins = 0;
    for (r, w) in rows.iter().zip(&want) {
        let size = w.iter().map(|x| x.abs()).fold(0f32, f32::max);
        spins += usize::from(size > 1e-3);
        for k in 0..3 {
            assert!((r[k] - w[k]).abs() <= 1e-5 * (1.0 + size), "{r:?} vs {w:?}");
        }
    }
    assert!(spins > 10, "the releases spin");
}
