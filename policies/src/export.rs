//! Export to the robot's STM32 firmware.
//!
//! * **Open loop** ([`open_loop_table`], [`table_header_c`]): the deterministic
//!   policy flown on the model's exact release, its servo commands sampled at
//!   the control rate (one row per period to touch-down, then a row of zeros).
//!   As C99: `#include <stdint.h>` only, no allocation, `static const int16_t`
//!   servo rates in milli-rad/s at the servo side (rounded, saturated at
//!   ±32767, never wrapped), the period, the row count, the servo order, model
//!   and policy hashes, and `cat_table_command(t_ms, out)`. With a
//!   [`PulseMapping`] it also carries the pulse widths of a 50 Hz
//!   continuous-rotation hobby servo.
//! * **Closed loop** ([`network_c`]): the actor and its observation
//!   normalisation as C arrays (float32, or int8 with one scale per layer) and
//!   `policy_act(const float obs[CAT_NET_OBS_DIM], float act[5])`, `obs` the
//!   actor's inputs (the checkpoint's `actor_inputs`, documented element by
//!   element with units in the header), `act` the normalised command in
//!   [−1, 1] (servo rate = act × `cat_net_rate_limit_rad_s`). A canonical
//!   policy (`CheckpointMeta::canonical_side`) takes the release side as its
//!   last input and mirrors the others and its command on side −1, as
//!   [`LearnedPolicy::action_mean`] does.

use crate::evaluate::{run_episode, Policy, RunOptions};
use crate::learned::LearnedPolicy;
use crate::mlp::{Dense, Mlp};
use cat_env::{ActionMode, EnvConfig, FlightSummary, Preset, ServoTable, OBS_NAMES};
use cat_env::{MIRROR_ACT_SIGN, MIRROR_OBS_SIGN};
use std::fmt::Write as _;

/// Rate-to-pulse mapping of a continuous-rotation hobby servo at 50 Hz:
/// `pulse_us = center_us + us_per_rad_s × rate`, saturated to [min_us, max_us].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PulseMapping {
    pub center_us: f64,
    pub us_per_rad_s: f64,
    pub min_us: f64,
    pub max_us: f64,
}

impl PulseMapping {
    pub fn pulse_us(&self, rate_rad_s: f64) -> u16 {
        (self.center_us + self.us_per_rad_s * rate_rad_s)
            .clamp(self.min_us, self.max_us)
            .round() as u16
    }
}

/// A servo rate in milli-rad/s, rounded and saturated (never wrapped).
pub fn to_mrad_s(rate_rad_s: f64) -> i16 {
    (rate_rad_s * 1000.0)
        .round()
        .clamp(i16::MIN as f64 + 1.0, i16::MAX as f64) as i16
}

/// FNV-1a, 64 bit: the model and policy hashes in exported headers.
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ *b as u64).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// Hashes of a policy's robot model (its TOML) and weights (its tensors).
pub fn hashes(policy: &LearnedPolicy) -> (u64, u64) {
    let model = fnv1a64(policy.meta.model.to_toml_string().as_bytes());
    let mut w = Vec::new();
    for (name, (shape, data)) in policy.tensors() {
        w.extend_from_slice(name.as_bytes());
        for s in shape {
            w.extend_from_slice(&(s as u64).to_le_bytes());
        }
        for x in data {
            w.extend_from_slice(&x.to_le_bytes());
        }
    }
    (model, fnv1a64(&w))
}

/// Why an export was refused.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    #[error("the table needs {bytes} bytes of flash, over the budget of {budget} bytes (--flash-budget)")]
    OverBudget { bytes: usize, budget: usize },
    #[error("the control period {0} s is not a whole number of milliseconds")]
    Period(f64),
    #[error(transparent)]
    Other(#[from] anyhow::Error),
}

/// The open-loop table of a policy on the model's exact release: rows at the
/// control rate to touch-down, then zeros. Returns the table (servo side,
/// rad/s, unquantised) and the flight it came from.
pub fn open_loop_table(policy: &LearnedPolicy) -> anyhow::Result<(ServoTable, FlightSummary)> {
    let mut cfg = EnvConfig::for_preset(Preset::Paper, policy.meta.model, ActionMode::ServoRates);
    cfg.control_hz = policy.meta.control_hz;
    cfg.max_time_s = policy.meta.max_time_s;
    commands_table(policy, &cfg, 0)
}

/// The servo commands `policy` gives on the release of `cfg` reset with `seed`,
/// as a table: a row per control period to touch-down, then a row of zeros at
/// the next period. Returns the table (servo side, rad/s) and the flight.
pub fn commands_table(
    policy: &dyn Policy,
    cfg: &EnvConfig,
    seed: u64,
) -> anyhow::Result<(ServoTable, FlightSummary)> {
    let ep = run_episode(policy, cfg, seed, RunOptions::TRACED)?;
    let period = 1.0 / cfg.control_hz;
    // Every trace point but the last is a control step; the last is the touch-down.
    let steps = ep.trace.len() - 1;
    let mut times: Vec<f64> = (0..steps).map(|k| k as f64 * period).collect();
    let mut rates: Vec<[f64; 5]> = ep.trace[..steps].iter().map(|p| p.servo_rates).collect();
    times.push(steps as f64 * period);
    rates.push([0.0; 5]);
    Ok((ServoTable::new(times, rates)?, ep.summary))
}

/// The table with every rate rounded to the milli-rad/s the firmware stores.
pub fn quantized(table: &ServoTable) -> ServoTable {
    let rates = table
        .rates
        .iter()
        .map(|r| r.map(|v| to_mrad_s(v) as f64 / 1000.0))
        .collect();
    ServoTable::new(table.times_s.clone(), rates).expect("same times")
}

/// Flash a table header's arrays take: int16 rates, and int16 pulses if mapped.
pub fn table_flash_bytes(rows: usize, pulse: bool) -> usize {
    rows * 5 * 2 * if pulse { 2 } else { 1 }
}

/// The open-loop table as one C99 header.
pub fn table_header_c(
    table: &ServoTable,
    period_s: f64,
    hashes: (u64, u64),
    pulse: Option<&PulseMapping>,
    flash_budget: usize,
) -> Result<String, ExportError> {
    let period_ms = (period_s * 1000.0).round();
    if (period_ms - period_s * 1000.0).abs() > 1e-9 || period_ms < 1.0 {
        return Err(ExportError::Period(period_s));
    }
    let rows = table.len();
    let bytes = table_flash_bytes(rows, pulse.is_some());
    if bytes > flash_budget {
        return Err(ExportError::OverBudget {
            bytes,
            budget: flash_budget,
        });
    }
    let mut s = String::new();
    let _ = writeln!(
        s,
        "/* Open-loop servo table of a cat-robot policy, generated by `policies export`."
    );
    let _ = writeln!(
        s,
        " * Servo rates at the servo side in milli-rad/s (legs: joint rate = servo rate / 0.607),"
    );
    let _ = writeln!(
        s,
        " * row k held for t in [k, k+1) periods; the last row (zeros) holds to the end."
    );
    if let Some(p) = pulse {
        let _ = writeln!(
            s,
            " * Pulses: continuous-rotation servo at 50 Hz, pulse_us = {} + {} * rate (rad/s), within [{}, {}] us.",
            p.center_us, p.us_per_rad_s, p.min_us, p.max_us
        );
    }
    let _ = writeln!(s, " */");
    let _ = writeln!(
        s,
        "#ifndef CAT_POLICY_TABLE_H\n#define CAT_POLICY_TABLE_H\n\n#include <stdint.h>\n"
    );
    let _ = writeln!(s, "#define CAT_TABLE_PERIOD_MS {}u", period_ms as u32);
    let _ = writeln!(s, "#define CAT_TABLE_ROWS {rows}u");
    let _ = writeln!(s, "#define CAT_TABLE_SERVOS 5u");
    let _ = writeln!(s, "#define CAT_TABLE_MODEL_HASH 0x{:016x}ull", hashes.0);
    let _ = writeln!(s, "#define CAT_TABLE_POLICY_HASH 0x{:016x}ull\n", hashes.1);
    let _ = writeln!(s, "/* Servo numbers of the columns. */");
    let _ = writeln!(
        s,
        "static const uint8_t cat_table_servo[CAT_TABLE_SERVOS] = {{2, 3, 5, 7, 9}};\n"
    );
    let _ = writeln!(
        s,
        "static const int16_t cat_table_mrad_s[CAT_TABLE_ROWS][CAT_TABLE_SERVOS] = {{"
    );
    for r in &table.rates {
        let q = r.map(to_mrad_s);
        let _ = writeln!(
            s,
            "    {{{}, {}, {}, {}, {}}},",
            q[0], q[1], q[2], q[3], q[4]
        );
    }
    let _ = writeln!(s, "}};\n");
    if let Some(p) = pulse {
        let _ = writeln!(
            s,
            "static const uint16_t cat_table_pulse_us[CAT_TABLE_ROWS][CAT_TABLE_SERVOS] = {{"
        );
        for r in &table.rates {
            let q = r.map(|v| p.pulse_us(to_mrad_s(v) as f64 / 1000.0));
            let _ = writeln!(
                s,
                "    {{{}, {}, {}, {}, {}}},",
                q[0], q[1], q[2], q[3], q[4]
            );
        }
        let _ = writeln!(s, "}};\n");
    }
    let _ = writeln!(
        s,
        "/* The five servo commands (milli-rad/s) in force t_ms after release. */"
    );
    let _ = writeln!(
        s,
        "static inline void cat_table_command(uint32_t t_ms, int16_t out[CAT_TABLE_SERVOS]) {{"
    );
    let _ = writeln!(s, "    uint32_t k = t_ms / CAT_TABLE_PERIOD_MS;");
    let _ = writeln!(s, "    uint32_t j;");
    let _ = writeln!(
        s,
        "    if (k >= CAT_TABLE_ROWS) {{\n        k = CAT_TABLE_ROWS - 1u;\n    }}"
    );
    let _ = writeln!(s, "    for (j = 0; j < CAT_TABLE_SERVOS; ++j) {{\n        out[j] = cat_table_mrad_s[k][j];\n    }}");
    let _ = writeln!(s, "}}\n\n#endif /* CAT_POLICY_TABLE_H */");
    Ok(s)
}

/// The open-loop table as JSON.
pub fn table_json(table: &ServoTable, period_s: f64, hashes: (u64, u64)) -> String {
    let rows: Vec<[i16; 5]> = table.rates.iter().map(|r| r.map(to_mrad_s)).collect();
    serde_json::to_string_pretty(&serde_json::json!({
        "period_s": period_s,
        "servo_order": [2, 3, 5, 7, 9],
        "unit": "milli-rad/s at the servo side",
        "model_hash": format!("{:016x}", hashes.0),
        "policy_hash": format!("{:016x}", hashes.1),
        "rows_mrad_s": rows,
    }))
    .expect("plain JSON")
}

/// One layer quantised to int8 with a symmetric per-layer scale.
pub fn quantize_layer(l: &Dense) -> (Vec<i8>, f32) {
    let max = l.weight.iter().fold(0f32, |m, w| m.max(w.abs()));
    let scale = if max > 0.0 { max / 127.0 } else { 1.0 };
    (
        l.weight
            .iter()
            .map(|w| (w / scale).round().clamp(-127.0, 127.0) as i8)
            .collect(),
        scale,
    )
}

/// The policy with its actor weights replaced by their int8 values (dequantised):
/// what the int8 firmware computes, for evaluation in Rust.
pub fn int8_policy(policy: &LearnedPolicy) -> LearnedPolicy {
    let mut p = policy.clone();
    p.actor = Mlp {
        layers: policy
            .actor
            .layers
            .iter()
            .map(|l| {
                let (q, s) = quantize_layer(l);
                Dense {
                    weight: q.iter().map(|v| *v as f32 * s).collect(),
                    ..l.clone()
                }
            })
            .collect(),
    };
    p
}

fn c_floats(v: impl IntoIterator<Item = f32>) -> String {
    v.into_iter()
        .map(|x| format!("{x:e}f"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Flash the network arrays take, bytes.
pub fn network_flash_bytes(policy: &LearnedPolicy, int8: bool) -> usize {
    let w: usize = policy.actor.layers.iter().map(|l| l.weight.len()).sum();
    let b: usize = policy.actor.layers.iter().map(|l| l.bias.len()).sum();
    let scales = if int8 {
        policy.actor.layers.len() * 4
    } else {
        0
    };
    let mirror = match policy.meta.canonical_side {
        true => (policy.actor_in.len() + 5) * 4,
        false => 0,
    };
    w * if int8 { 1 } else { 4 } + b * 4 + scales + 2 * policy.actor_in.len() * 4 + 5 * 4 + mirror
}

/// The actor and its normalisation as C99, with `policy_act`.
pub fn network_c(policy: &LearnedPolicy, int8: bool, hashes: (u64, u64)) -> String {
    let m = &policy.meta;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "/* Closed-loop actor of a cat-robot policy, generated by `policies export`."
    );
    let _ = writeln!(
        s,
        " * policy_act(obs, act): obs the actor's inputs in the order below, act the"
    );
    let _ = writeln!(s, " * normalised command in [-1, 1]; servo rate (rad/s, servo side) = act * cat_net_rate_limit_rad_s.");
    let _ = writeln!(
        s,
        " * Weights: {}. Inputs (each tagged: [sensor] the robot's own sensors,",
        if int8 {
            "int8, one scale per layer"
        } else {
            "float32"
        }
    );
    let _ = writeln!(
        s,
        " * [estimate] computed by the firmware from them, [privileged] only known in"
    );
    let _ = writeln!(
        s,
        " * simulation; the height estimate is the release range less g t^2 / 2, never"
    );
    let _ = writeln!(
        s,
        " * below 0, g = {} m/s^2; obs[i] is CatEnv's observation element j):",
        cat_env::flight::GRAVITY
    );
    let firmware = policy.firmware_inputs();
    for (i, &j) in firmware.iter().enumerate() {
        let _ = writeln!(s, " *   obs[{i:2}] (element {j:2}) {}", OBS_NAMES[j]);
    }
    let canonical = m.canonical_side;
    if canonical {
        let _ = writeln!(s, " * Canonical: on a release of side -1 (the last input < 0) the actor reads the\n * mirror image of the other inputs (times cat_net_mirror_obs) and its command is\n * mirrored back (times cat_net_mirror_act): the robot's symmetry about its x-z plane.");
    }
    let _ = writeln!(s, " */");
    let _ = writeln!(s, "#ifndef CAT_POLICY_NET_H\n#define CAT_POLICY_NET_H\n\n#include <stdint.h>\n#include <math.h>\n");
    let n_in = policy.actor_in.len();
    let _ = writeln!(s, "#define CAT_NET_OBS_DIM {}", firmware.len());
    let _ = writeln!(s, "#define CAT_NET_IN_DIM {n_in}");
    let _ = writeln!(s, "#define CAT_NET_ACT_DIM 5");
    let _ = writeln!(s, "#define CAT_NET_MODEL_HASH 0x{:016x}ull", hashes.0);
    let _ = writeln!(s, "#define CAT_NET_POLICY_HASH 0x{:016x}ull\n", hashes.1);
    let inv_std: Vec<f32> = policy
        .actor_in
        .iter()
        .map(|i| (1.0 / (i.var + 1e-8).sqrt()) as f32)
        .collect();
    let _ = writeln!(
        s,
        "static const float cat_net_obs_mean[CAT_NET_IN_DIM] = {{{}}};",
        c_floats(policy.actor_in.iter().map(|i| i.mean as f32))
    );
    let _ = writeln!(
        s,
        "static const float cat_net_obs_inv_std[CAT_NET_IN_DIM] = {{{}}};",
        c_floats(inv_std)
    );
    let _ = writeln!(
        s,
        "static const float cat_net_obs_clip = {:e}f;",
        m.obs_clip as f32
    );
    let _ = writeln!(
        s,
        "static const float cat_net_rate_limit_rad_s[CAT_NET_ACT_DIM] = {{{}}};\n",
        c_floats(m.model.servos.rate_limit_rad_s.iter().map(|v| *v as f32))
    );
    if canonical {
        let _ = writeln!(
            s,
            "static const float cat_net_mirror_obs[CAT_NET_IN_DIM] = {{{}}};",
            c_floats(policy.actor_in.iter().map(|i| MIRROR_OBS_SIGN[i.obs_index]))
        );
        let _ = writeln!(
            s,
            "static const float cat_net_mirror_act[CAT_NET_ACT_DIM] = {{{}}};\n",
            c_floats(MIRROR_ACT_SIGN.iter().copied())
        );
    }
    let inertia = cat_env::sensors::release_inertia(&m.model, &cat_env::Release::paper().shape_rad);
    let _ = writeln!(
        s,
        "/* The release shape's locked inertia about the centre of mass, front half axes, kg m^2\n * (the nominal robot's). At release the joints are still, and the angular momentum\n * estimate starts as cat_release_momentum(gyro at release): the firmware keeps it\n * fixed in the world and turns it into the front half's axes with the attitude\n * estimate that gives it the gravity direction (CatEnv's sensors model). */"
    );
    let rows: Vec<String> = (0..3)
        .map(|i| format!("{{{}}}", c_floats((0..3).map(|j| inertia[(i, j)] as f32))))
        .collect();
    let _ = writeln!(
        s,
        "static const float cat_release_inertia[3][3] = {{{}}};",
        rows.join(", ")
    );
    let _ = writeln!(
        s,
        "static inline void cat_release_momentum(const float gyro[3], float l[3]) {{\n    int i;\n    for (i = 0; i < 3; ++i) {{\n        l[i] = cat_release_inertia[i][0] * gyro[0] + cat_release_inertia[i][1] * gyro[1] + cat_release_inertia[i][2] * gyro[2];\n    }}\n}}\n"
    );
    for (k, l) in policy.actor.layers.iter().enumerate() {
        if int8 {
            let (q, scale) = quantize_layer(l);
            let rows: Vec<String> = q
                .chunks(l.inputs)
                .map(|r| {
                    format!(
                        "{{{}}}",
                        r.iter()
                            .map(|v| v.to_string())
                            .collect::<Vec<_>>()
                            .join(", ")
                    )
                })
                .collect();
            let _ = writeln!(
                s,
                "static const int8_t cat_net_w{k}[{}][{}] = {{\n    {}}};",
                l.outputs,
                l.inputs,
                rows.join(",\n    ")
            );
            let _ = writeln!(s, "static const float cat_net_s{k} = {scale:e}f;");
        } else {
            let rows: Vec<String> = l
                .weight
                .chunks(l.inputs)
                .map(|r| format!("{{{}}}", c_floats(r.iter().copied())))
                .collect();
            let _ = writeln!(
                s,
                "static const float cat_net_w{k}[{}][{}] = {{\n    {}}};",
                l.outputs,
                l.inputs,
                rows.join(",\n    ")
            );
        }
        let _ = writeln!(
            s,
            "static const float cat_net_b{k}[{}] = {{{}}};",
            l.outputs,
            c_floats(l.bias.iter().copied())
        );
    }
    let widths: Vec<usize> = policy.actor.layers.iter().map(|l| l.outputs).collect();
    let max_w = widths.iter().chain([&n_in]).max().copied().unwrap_or(n_in);
    let _ = writeln!(
        s,
        "\nstatic void policy_act(const float obs[CAT_NET_OBS_DIM], float act[CAT_NET_ACT_DIM]) {{"
    );
    let _ = writeln!(s, "    float a[{max_w}], b[{max_w}];\n    int i, o;");
    if canonical {
        let _ = writeln!(s, "    const int mirror = obs[CAT_NET_IN_DIM] < 0.0f;");
    }
    let _ = writeln!(s, "    for (i = 0; i < CAT_NET_IN_DIM; ++i) {{");
    let x = match canonical {
        true => "(mirror ? cat_net_mirror_obs[i] * obs[i] : obs[i])",
        false => "obs[i]",
    };
    let _ = writeln!(
        s,
        "        float z = ({x} - cat_net_obs_mean[i]) * cat_net_obs_inv_std[i];"
    );
    let _ = writeln!(s, "        a[i] = z > cat_net_obs_clip ? cat_net_obs_clip : (z < -cat_net_obs_clip ? -cat_net_obs_clip : z);\n    }}");
    let last = policy.actor.layers.len() - 1;
    for (k, l) in policy.actor.layers.iter().enumerate() {
        let (src, dst) = if k % 2 == 0 { ("a", "b") } else { ("b", "a") };
        let _ = writeln!(
            s,
            "    for (o = 0; o < {}; ++o) {{\n        float acc = 0.0f;",
            l.outputs
        );
        let _ = writeln!(s, "        for (i = 0; i < {}; ++i) {{\n            acc += {}cat_net_w{k}[o][i] * {src}[i];\n        }}", l.inputs, if int8 { "(float)" } else { "" });
        let scaled = if int8 {
            format!("cat_net_s{k} * acc")
        } else {
            "acc".into()
        };
        if k < last {
            let _ = writeln!(
                s,
                "        {dst}[o] = tanhf(cat_net_b{k}[o] + {scaled});\n    }}"
            );
        } else {
            let _ = writeln!(
                s,
                "        {{\n            float y = cat_net_b{k}[o] + {scaled};"
            );
            if canonical {
                let _ = writeln!(s, "            y = mirror ? cat_net_mirror_act[o] * y : y;");
            }
            let _ = writeln!(s, "            act[o] = y > 1.0f ? 1.0f : (y < -1.0f ? -1.0f : y);\n        }}\n    }}");
        }
    }
    let _ = writeln!(s, "}}\n\n#endif /* CAT_POLICY_NET_H */");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn milli_rad_s_saturate_instead_of_wrapping() {
        assert_eq!(to_mrad_s(4.8564), 4856);
        assert_eq!(to_mrad_s(-15.0), -15000);
        assert_eq!(to_mrad_s(40.0), i16::MAX);
        assert_eq!(to_mrad_s(-40.0), -i16::MAX);
    }

    #[test]
    fn fnv_matches_the_reference_vectors() {
        assert_eq!(fnv1a64(b""), 0xcbf29ce484222325);
        assert_eq!(fnv1a64(b"a"), 0xaf63dc4c8601ec8c);
    }

    #[test]
    fn an_over_budget_table_is_refused() {
        let t = ServoTable::new(
            (0..100).map(|k| k as f64 * 0.02).collect(),
            vec![[1.0; 5]; 100],
        )
        .unwrap();
        assert!(!matches!(
            table_header_c(&t, 0.02, (0, 0), None, 1024),
            Err(ExportError::OverBudget { bytes: 1000, .. })
        ));
        assert!(matches!(
            table_header_c(&t, 0.02, (0, 0), None, 999),
            Err(ExportError::OverBudget {
                bytes: 1000,
                budget: 999
            })
        ));
        assert!(matches!(
            table_header_c(&t, 0.0205, (0, 0), None, 4096),
            Err(ExportError::Period(_))
        ));
    }
}
