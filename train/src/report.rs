//! The verdict of a run: the learned policy against the paper's schedule and
//! the open-loop baselines, on the model's exact drop and on randomised
//! releases; plots of the learned motion and the learning curve.

use anyhow::Result;
use cat_env::landing::LandingConfig;
use cat_env::{ActionMode, EnvConfig, FlightSummary, Preset, ServoTable};
use cat_policies::evaluate::{
    evaluate_many, run_episode, Episode, EvalStats, LandingStats, RunOptions,
};
use cat_policies::plot::{panels, Panel, Series};
use cat_policies::{LearnedPolicy, PaperSchedule, Policy};
use rayon::prelude::*;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The committed baselines (`policies tune-paper --tilt 5`, `policies optimize --tilt 1`;
/// `results/README.md` gives their commands). The optimize table is the best
/// table the project finds for the exact drop, from nothing.
fn baseline_path(file: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join("results")
        .join(file)
}

struct Entry {
    name: String,
    policy: Box<dyn Policy>,
}

fn row(name: &str, s: &FlightSummary) -> String {
    format!(
        "| {name} | {:.2} | {:.3} | {:.3} | {} | {} | {} | {:.3} | {:.3} | {:.3} | {:.3} |",
        s.flip_deg,
        s.tilt_front_deg,
        s.tilt_back_deg,
        if s.landing_ready { "yes" } else { "no" },
        if s.success(10.0) { "yes" } else { "no" },
        if s.success(1.0) { "yes" } else { "no" },
        s.energy.total_j(),
        s.energy.w1_j(),
        s.energy.w2_j(),
        s.energy.w7_j()
    )
}

fn robust_row(name: &str, st: &EvalStats) -> String {
    format!(
        "| {name} | {:.1} % | {:.1} % | {:.2} / {:.2} / {:.2} | {:.2} / {:.2} | {:.3} |",
        100.0 * st.flight_success_rate,
        100.0 * st.landing_ready_rate,
        st.tilt_front_deg.mean,
        st.tilt_front_deg.p95,
        st.tilt_front_deg.max,
        st.tilt_back_deg.mean,
        st.tilt_back_deg.p95,
        st.energy_j.mean
    )
}

/// The task's landing: rapier, the servos holding, this long after touch-down, s.
pub const LANDING_TIME_S: f64 = 1.0;

/// The stall torques every landing result is given at, N m at the servo
/// shaft (docs/landing.md).
pub const STALL_TORQUES_NM: [f64; 2] = [1.0, 2.0];

/// Robust releases the report lands the learned policy on (the first of its
/// robust evaluation's): a landing costs about 56 ms, a flight 0.1 ms.
pub const ROBUST_LANDINGS: usize = 200;

/// `base` with the task's rapier landing at `stall_torque_nm`.
pub fn with_landing(base: &EnvConfig, stall_torque_nm: f64) -> EnvConfig {
    EnvConfig {
        landing: Some(LandingConfig {
            duration_s: LANDING_TIME_S,
            stall_torque_nm,
            ..LandingConfig::default()
        }),
        ..*base
    }
}

fn landing_row(name: &str, stall_nm: f64, ep: &Episode) -> String {
    let e_flight = ep.summary.energy.total_j();
    match ep.landing() {
        Some(l) => format!(
            "| {name} | {stall_nm} | {} | {} | {:.1} / {:.1} | {:.3} | {:.3} | {:.3} |",
            if l.on_feet { "**yes**" } else { "no" },
            if l.at_rest { "yes" } else { "no" },
            l.rest_tilt_front_deg,
            l.rest_tilt_back_deg,
            e_flight,
            l.energy_after_touchdown_j,
            e_flight + l.energy_after_touchdown_j
        ),
        None => format!("| {name} | {stall_nm} | no touch-down | | | {e_flight:.3} | | |"),
    }
}

/// Evaluate, write `report.md` and the plots into `dir`, and return the report.
pub fn write_report(
    learned: &LearnedPolicy,
    dir: &Path,
    robust_episodes: usize,
    train_wall_s: f64,
) -> Result<String> {
    let model = learned.meta.model;
    let mut entries = vec![
        Entry {
            name: format!("learned ({})", learned.meta.preset),
            policy: Box::new(learned.clone()),
        },
        Entry {
            name: "paper (β = 60°, 8 rad/s)".into(),
            policy: Box::new(PaperSchedule::baseline().to_table()?),
        },
    ];
    for (name, file) in [
        ("tune-paper best, tilts ≤ 5°", "tune_paper_5deg.csv"),
        ("best table (`optimize`), tilts ≤ 1°", "optimize_1deg.csv"),
    ] {
        if let Ok(t) = ServoTable::load(&baseline_path(file)) {
            entries.push(Entry {
                name: name.into(),
                policy: Box::new(t),
            });
        }
    }
    let paper_cfg = EnvConfig::for_preset(Preset::Paper, model, ActionMode::ServoRates);
    let robust_cfg = EnvConfig::for_preset(Preset::Robust, model, ActionMode::ServoRates);
    let exact: Vec<Episode> = entries
        .iter()
        .map(|e| run_episode(e.policy.as_ref(), &paper_cfg, 0, RunOptions::TRACED))
        .collect::<Result<_>>()?;
    let robust: Vec<EvalStats> = entries
        .iter()
        .map(|e| {
            evaluate_many(
                e.policy.as_ref(),
                &robust_cfg,
                robust_episodes,
                2024,
                RunOptions::default(),
            )
            .map(|s| EvalStats::of(&s))
        })
        .collect::<Result<_>>()?;
    // The landings: every entry on the exact drop; the learned policy on
    // robust releases too when it was trained for them.
    // (In parallel: a landing costs some 56 ms.)
    let landed: Vec<Vec<Episode>> = STALL_TORQUES_NM
        .iter()
        .map(|&nm| {
            let cfg = with_landing(&paper_cfg, nm);
            entries
                .par_iter()
                .map(|e| run_episode(e.policy.as_ref(), &cfg, 0, RunOptions::default()))
                .collect::<Result<Vec<_>>>()
        })
        .collect::<Result<_>>()?;
    let robust_landings: Vec<Option<LandingStats>> = match learned.meta.preset {
        Preset::Robust => STALL_TORQUES_NM
            .iter()
            .map(|&nm| {
                let n = ROBUST_LANDINGS.min(robust_episodes);
                let eps = evaluate_many(
                    learned,
                    &with_landing(&robust_cfg, nm),
                    n,
                    2024,
                    RunOptions::default(),
                )?;
                Ok(LandingStats::of(
                    &eps.iter().map(|e| e.landing().copied()).collect::<Vec<_>>(),
                ))
            })
            .collect::<Result<_>>()?,
        Preset::Paper => Vec::new(),
    };

    let mut s = String::new();
    let _ = writeln!(s, "# Training report\n");
    let _ = writeln!(
        s,
        "Policy trained on the `{}` preset for {} environment steps ({} updates) in {:.1} s of wall time.\n",
        learned.meta.preset, learned.meta.global_step, learned.meta.update, train_wall_s
    );
    if let Some(im) = learned.meta.hyperparameters.get("imitate") {
        let im: crate::config::Imitation = serde_json::from_value(im.clone())?;
        let weight = if im.coef_end == im.coef {
            format!("held at a weight of {}", im.coef)
        } else {
            format!("with a weight of {} moving to {}", im.coef, im.coef_end)
        };
        let _ = writeln!(
            s,
            "Its actor was cloned from the open-loop tables in `{}` for {} epochs first, and their squared error stayed in PPO's loss, {weight} (`train --imitate`).\n",
            im.tables.display(),
            im.epochs,
        );
    }
    let _ = writeln!(s, "## The model's exact 2 m drop, to touch-down\n");
    let _ = writeln!(
        s,
        "| policy | flip (°) | tilt F (°) | tilt B (°) | landing-ready | success 10° | success 1° | E (J) | W1 (J) | W2 (J) | W7 (J) |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|---|");
    for (e, ep) in entries.iter().zip(&exact) {
        let _ = writeln!(s, "{}", row(&e.name, &ep.summary));
    }
    let _ = writeln!(
        s,
        "\n## {robust_episodes} releases of the `robust` preset (roll 180 ± 45°, pitch ± 20°, spin ≤ 1 rad/s, drop 1.2–3 m, masses ± 10 %, servo limits ± 15 %, the sensor errors and latency of docs/model.md)\n"
    );
    let _ = writeln!(s, "| policy | flight success (10°) | landing-ready | tilt F mean / p95 / worst (°) | tilt B mean / p95 (°) | mean E (J) |");
    let _ = writeln!(s, "|---|---|---|---|---|---|");
    for (e, st) in entries.iter().zip(&robust) {
        let _ = writeln!(s, "{}", robust_row(&e.name, st));
    }
    let _ = writeln!(
        s,
        "\n## Landing on its feet: rapier, servos holding, {LANDING_TIME_S} s after touch-down (the exact drop)\n"
    );
    let _ = writeln!(s, "| policy | stall torque (N m) | on its feet | at rest | rest tilts F / B (°) | E flight (J) | E landing (J) | E total (J) |");
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|");
    for (k, e) in entries.iter().enumerate() {
        for (nm, eps) in STALL_TORQUES_NM.iter().zip(&landed) {
            let _ = writeln!(s, "{}", landing_row(&e.name, *nm, &eps[k]));
        }
    }
    if !robust_landings.is_empty() {
        let _ = writeln!(
            s,
            "\nThe learned policy on the first {} of the robust releases above:\n",
            ROBUST_LANDINGS.min(robust_episodes)
        );
        let _ = writeln!(s, "| stall torque (N m) | on its feet | at rest | still moving / on its back / on its side / diverged | E landing mean (J) |");
        let _ = writeln!(s, "|---|---|---|---|---|");
        for (nm, st) in STALL_TORQUES_NM.iter().zip(&robust_landings) {
            if let Some(st) = st {
                let f = st.failures;
                let _ = writeln!(
                    s,
                    "| {nm} | {:.1} % | {:.1} % | {} / {} / {} / {} | {:.3} |",
                    100.0 * st.on_feet_rate,
                    100.0 * st.at_rest_rate,
                    f.still_moving,
                    f.on_its_back,
                    f.on_its_side,
                    f.diverged,
                    st.energy_after_touchdown_j.mean
                );
            }
        }
    }
    // The targets, checked. An energy only counts for a policy that lands:
    // an untrained one is cheap because it does nothing.
    let l = &exact[0].summary;
    let lands = l.success(1.0);
    let verdict = |better: bool| match (lands, better) {
        (false, _) => "no (it does not land within 1°, so its E does not count)",
        (true, true) => "yes",
        (true, false) => "no",
    };
    let _ = writeln!(s, "\n## Verdict\n");
    let _ = writeln!(
        s,
        "- Both tilts ≤ 1° and landing-ready on the exact drop: **{}** ({:.3}°, {:.3}°).",
        if l.success(1.0) { "yes" } else { "no" },
        l.tilt_front_deg,
        l.tilt_back_deg
    );
    if let Some(k) = entries
        .iter()
        .position(|e| e.name.starts_with("tune-paper"))
    {
        let e_t = exact[k].summary.energy.total_j();
        let _ = writeln!(
            s,
            "- E below the best tune-paper schedule ({e_t:.3} J): **{}** ({:.3} J).",
            verdict(l.energy.total_j() < e_t),
            l.energy.total_j()
        );
    }
    if let Some(k) = entries
        .iter()
        .position(|e| e.name.starts_with("best table"))
    {
        let e_o = exact[k].summary.energy.total_j();
        let _ = writeln!(
            s,
            "- E within 10 % of the best table (`optimize --tilt 1`, {e_o:.3} J): **{}** ({:+.1} %).",
            verdict(l.energy.total_j() <= 1.1 * e_o),
            100.0 * (l.energy.total_j() / e_o - 1.0)
        );
    }
    let on_feet = |k: usize| match landed[k][0].landing() {
        Some(l) if l.on_feet => "yes",
        _ => "no",
    };
    let _ = writeln!(
        s,
        "- On its feet {LANDING_TIME_S} s after touch-down on the exact drop (the task): **{}** at {} N m, **{}** at {} N m.",
        on_feet(0),
        STALL_TORQUES_NM[0],
        on_feet(1),
        STALL_TORQUES_NM[1]
    );
    let _ = writeln!(
        s,
        "- Robust flight success: learned {:.1} % against the paper's {:.1} %.",
        100.0 * robust[0].flight_success_rate,
        100.0 * robust[1].flight_success_rate
    );
    let stands: Vec<String> = STALL_TORQUES_NM
        .iter()
        .zip(&robust_landings)
        .filter_map(|(nm, st)| {
            st.map(|st| format!("**{:.1} %** at {nm} N m", 100.0 * st.on_feet_rate))
        })
        .collect();
    if !stands.is_empty() {
        let _ = writeln!(
            s,
            "- Robust landings on its feet, the first {} releases, {LANDING_TIME_S} s after touch-down: {}.",
            ROBUST_LANDINGS.min(robust_episodes),
            stands.join(", ")
        );
    }
    let _ = writeln!(s, "\nPlots: `motion.png` (joint angles and servo rates, learned beside the paper's), `learning_curve.png`.");

    plot_motion(&dir.join("motion.png"), &exact[0], &exact[1])?;
    plot_learning_curve(dir)?;
    cat_env::io::write_atomic(&dir.join("report.md"), s.as_bytes())?;
    Ok(s)
}

/// Joint angles (`motion.png`) and servo commands (`servo_rates.png`), one panel
/// per servo, the learned policy beside the paper's schedule.
fn plot_motion(path: &Path, learned: &Episode, paper: &Episode) -> Result<()> {
    let joints = [
        "q2 fore legs (deg)",
        "q3 hind legs (deg)",
        "q5 front twist (deg)",
        "q7 waist (deg)",
        "q9 back twist (deg)",
    ];
    let angle_panels: Vec<Panel> = joints
        .iter()
        .enumerate()
        .map(|(j, name)| {
            let s = |label: &'static str, ep: &Episode| Series {
                label,
                points: ep
                    .trace
                    .iter()
                    .map(|p| (p.t_s, p.joints_rad[j].to_degrees()))
                    .collect(),
                markers_only: false,
            };
            Panel::linear(name, vec![s("learned", learned), s("paper", paper)])
        })
        .collect();
    panels(
        path,
        "Joint angles: learned policy vs the paper's schedule",
        "time (s)",
        &angle_panels,
    )?;
    let servos = [
        "servo 2 (rad/s)",
        "servo 3 (rad/s)",
        "servo 5 (rad/s)",
        "servo 7 (rad/s)",
        "servo 9 (rad/s)",
    ];
    let rate_panels: Vec<Panel> = servos
        .iter()
        .enumerate()
        .map(|(j, name)| {
            let s = |label: &'static str, ep: &Episode| {
                let mut pts = Vec::new();
                for w in ep.trace.windows(2) {
                    pts.push((w[0].t_s, w[0].servo_rates[j]));
                    pts.push((w[1].t_s, w[0].servo_rates[j]));
                }
                Series {
                    label,
                    points: pts,
                    markers_only: false,
                }
            };
            Panel::linear(name, vec![s("learned", learned), s("paper", paper)])
        })
        .collect();
    panels(
        &path.with_file_name("servo_rates.png"),
        "Servo rate commands: learned vs paper",
        "time (s)",
        &rate_panels,
    )
}

/// `learning_curve.png` from `progress.csv`: against environment steps, one
/// panel per figure with its unit, as TensorBoard shows them.
fn plot_learning_curve(dir: &Path) -> Result<()> {
    let text = std::fs::read_to_string(dir.join("progress.csv"))?;
    let header: Vec<&str> = text.lines().next().unwrap_or("").split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name);
    let cols = [
        "global_step",
        "episodes",
        "episodic_return",
        "success_rate",
        "tilt_front_deg",
        "tilt_back_deg",
        "energy_j",
    ]
    .map(col);
    let cols: Option<Vec<usize>> = cols.into_iter().collect();
    let Some(&[step, eps, ret, succ, tf, tb, e]) = cols.as_deref() else {
        anyhow::bail!(
            "{}: not a progress.csv header",
            dir.join("progress.csv").display()
        );
    };
    let rows: Vec<Vec<f64>> = text
        .lines()
        .skip(1)
        .map(|l| {
            l.split(',')
                .map(|x| x.parse().unwrap_or(f64::NAN))
                .collect()
        })
        .filter(|f: &Vec<f64>| f.len() == header.len() && f[eps] > 0.0)
        .collect();
    if rows.is_empty() {
        return Ok(());
    }
    let series = |label, k: usize, scale: f64| Series {
        label,
        points: rows.iter().map(|f| (f[step], scale * f[k])).collect(),
        markers_only: false,
    };
    panels(
        &dir.join("learning_curve.png"),
        "Learning curve (means of the episodes that ended in each update)",
        "environment steps",
        &[
            Panel::linear("episodic return", vec![series("return", ret, 1.0)]),
            Panel::linear("success (%)", vec![series("success", succ, 100.0)]),
            Panel {
                y_label: "landing tilt (deg, log)",
                series: vec![series("front half", tf, 1.0), series("back half", tb, 1.0)],
                log_y: true,
            },
            Panel::linear("E (J)", vec![series("servo work", e, 1.0)]),
        ],
    )
}
