//! The paper's Section III studies, reproduced on the exact model.
//!
//! Every point is one release of docs/model.md with the paper's schedule for
//! (β, ω_L), flown in free fall to 0.65 s as the model's figures prescribe.

use crate::paper::PaperSchedule;
use crate::plot::{heat_map, line_chart, Series};
use crate::theory::{adams, eq14_is, eq15_i, eq16_flip_deg, eq16_turning_rate};
use anyhow::Context as _;
use cat_env::table::{fly_table, Ending};
use cat_env::{FlightSummary, Release, RobotModel};
use std::fmt::Write as _;
use std::path::Path;

/// Swing angles of the β study, degrees.
pub const BETAS_DEG: [f64; 10] = [0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 90.0];
/// The paper schedule's twist: 12.56 rad/s for 0.5 s, rad.
pub const PAPER_TWIST_RAD: f64 = 12.56 * 0.5;
/// Leg rates of the ω_L study, rad/s.
pub const LEG_RATES: [f64; 4] = [8.0, 12.0, 16.0, 20.0];

/// One point of a study.
#[derive(Debug, Clone, Copy)]
pub struct SweepPoint {
    pub beta_deg: f64,
    pub leg_rate: f64,
    pub summary: FlightSummary,
}

/// Fly the paper's schedule for (β, ω_L) in free fall to 0.65 s.
pub fn paper_point(
    model: &RobotModel,
    beta_deg: f64,
    leg_rate: f64,
    max_step_s: f64,
) -> anyhow::Result<SweepPoint> {
    let table = PaperSchedule::paper(beta_deg.to_radians(), leg_rate).to_table()?;
    let (summary, _) = fly_table(
        model,
        &Release::paper(),
        &table,
        Ending::FreeFall { time_s: 0.65 },
        max_step_s,
    )?;
    Ok(SweepPoint {
        beta_deg,
        leg_rate,
        summary,
    })
}

/// Flip of a twist with the legs held at β from release (the closed form's
/// own assumption), exact model, degrees.
pub fn held_legs_flip_deg(
    model: &RobotModel,
    beta_rad: f64,
    max_step_s: f64,
) -> anyhow::Result<f64> {
    let mut release = Release::paper();
    release.shape_rad[0] = beta_rad;
    release.shape_rad[1] = beta_rad;
    let table = cat_env::ServoTable::new(
        vec![0.0, 0.5],
        vec![[0.0, 0.0, 12.56, 0.0, 12.56], [0.0; 5]],
    )?;
    let (s, _) = fly_table(
        model,
        &release,
        &table,
        Ending::FreeFall { time_s: 0.65 },
        max_step_s,
    )?;
    Ok(s.flip_deg)
}

fn csv_of(points: &[SweepPoint]) -> String {
    let mut s = String::from(
        "beta_deg,leg_rate_rad_s,flip_deg,tilt_front_deg,tilt_back_deg,energy_j,w1_j,w2_j,w7_j,eq16_flip_deg\n",
    );
    for p in points {
        let e = &p.summary.energy;
        let _ = writeln!(
            s,
            "{},{},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6}",
            p.beta_deg,
            p.leg_rate,
            p.summary.flip_deg,
            p.summary.tilt_front_deg,
            p.summary.tilt_back_deg,
            e.total_j(),
            e.w1_j(),
            e.w2_j(),
            e.w7_j(),
            eq16_flip_deg(p.beta_deg.to_radians(), PAPER_TWIST_RAD)
        );
    }
    s
}

/// Run every study and write CSV, PNG and `summary.md` into `out`.
pub fn run_sweep(model: &RobotModel, out: &Path, max_step_s: f64) -> anyhow::Result<String> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let write =
        |name: &str, text: &str| cat_env::io::write_atomic(&out.join(name), text.as_bytes());
    let beta: Vec<SweepPoint> = BETAS_DEG
        .iter()
        .map(|&b| paper_point(model, b, 8.0, max_step_s))
        .collect::<anyhow::Result<_>>()?;
    let rate: Vec<SweepPoint> = LEG_RATES
        .iter()
        .map(|&w| paper_point(model, 60.0, w, max_step_s))
        .collect::<anyhow::Result<_>>()?;
    let mut grid = Vec::new();
    for &b in &BETAS_DEG {
        for &w in &LEG_RATES {
            grid.push(paper_point(model, b, w, max_step_s)?);
        }
    }
    let held: Vec<f64> = BETAS_DEG
        .iter()
        .map(|&b| held_legs_flip_deg(model, b.to_radians(), max_step_s))
        .collect::<anyhow::Result<_>>()?;
    write("beta_sweep.csv", &csv_of(&beta))?;
    write("leg_rate_sweep.csv", &csv_of(&rate))?;
    write("grid_sweep.csv", &csv_of(&grid))?;

    // Fig. 4: turning rate. Fig. 5: inertias.
    let pts = |f: &dyn Fn(f64) -> f64| -> Vec<(f64, f64)> {
        (0..=90).map(|d| (d as f64, f(d as f64))).collect()
    };
    let twist_rad = PAPER_TWIST_RAD;
    line_chart(
        &out.join("fig04_turning_rate.png"),
        "Turning rate vs swing angle (Fig. 4)",
        "swing angle beta (deg)",
        "turning rate R_t = flip / twist",
        &[
            Series {
                label: "paper eq. (16)",
                points: pts(&|d| eq16_turning_rate(d.to_radians())),
                markers_only: false,
            },
            Series {
                label: "exact model, legs held at beta",
                points: BETAS_DEG
                    .iter()
                    .zip(&held)
                    .map(|(&b, &f)| (b, f.to_radians() / twist_rad))
                    .collect(),
                markers_only: false,
            },
            Series {
                label: "exact model, paper schedule",
                points: beta
                    .iter()
                    .map(|p| (p.beta_deg, p.summary.flip_deg.to_radians() / twist_rad))
                    .collect(),
                markers_only: false,
            },
        ],
    )?;
    // (β in degrees, exact I_s, exact I): one shape frame per point.
    let exact: Vec<(f64, f64, f64)> = (0..=18)
        .map(|k| {
            let b = 5.0 * k as f64;
            let (i_s, i) = cat_env::dynamics::half_inertias(model, b.to_radians());
            (b, i_s, i)
        })
        .collect();
    line_chart(
        &out.join("fig05_inertia.png"),
        "Moments of inertia of one half vs swing angle (Fig. 5)",
        "swing angle beta (deg)",
        "kg m^2 x 1e-3",
        &[
            Series {
                label: "I_s eq. (14)",
                points: pts(&|d| 1e3 * eq14_is(d.to_radians())),
                markers_only: false,
            },
            Series {
                label: "I eq. (15)",
                points: pts(&|d| 1e3 * eq15_i(d.to_radians())),
                markers_only: false,
            },
            Series {
                label: "I_s exact",
                points: exact.iter().map(|&(b, i_s, _)| (b, 1e3 * i_s)).collect(),
                markers_only: true,
            },
            Series {
                label: "I exact",
                points: exact.iter().map(|&(b, _, i)| (b, 1e3 * i)).collect(),
                markers_only: true,
            },
        ],
    )?;
    line_chart(
        &out.join("fig07_flip_vs_beta.png"),
        "Flip angle vs swing angle, legs at 8 rad/s (Fig. 7)",
        "swing angle beta (deg)",
        "flip angle (deg)",
        &[
            Series {
                label: "exact model, paper schedule",
                points: beta
                    .iter()
                    .map(|p| (p.beta_deg, p.summary.flip_deg))
                    .collect(),
                markers_only: false,
            },
            Series {
                label: "exact model, legs held at beta",
                points: BETAS_DEG.iter().zip(&held).map(|(&b, &f)| (b, f)).collect(),
                markers_only: false,
            },
            Series {
                label: "paper eq. (16) x twist",
                points: pts(&|d| eq16_flip_deg(d.to_radians(), twist_rad)),
                markers_only: false,
            },
            Series {
                label: "paper ADAMS (quoted values)",
                points: vec![
                    (0.0, adams::FLIP_BETA_0_DEG),
                    (60.0, adams::FLIP_BETA_60_DEG),
                    (90.0, adams::FLIP_BETA_90_DEG),
                ],
                markers_only: true,
            },
        ],
    )?;
    let energy_series =
        |pts: &[SweepPoint], x: &dyn Fn(&SweepPoint) -> f64| -> Vec<Series<'static>> {
            let e = |f: fn(&cat_env::Energy) -> f64| {
                pts.iter().map(|p| (x(p), f(&p.summary.energy))).collect()
            };
            vec![
                Series {
                    label: "E total",
                    points: e(cat_env::Energy::total_j),
                    markers_only: false,
                },
                Series {
                    label: "W1 twist (5+9)",
                    points: e(cat_env::Energy::w1_j),
                    markers_only: false,
                },
                Series {
                    label: "W2 legs (2+3)",
                    points: e(cat_env::Energy::w2_j),
                    markers_only: false,
                },
                Series {
                    label: "W7 waist",
                    points: e(cat_env::Energy::w7_j),
                    markers_only: false,
                },
            ]
        };
    line_chart(
        &out.join("fig11_energy_vs_beta.png"),
        "Servo work vs swing angle, legs at 8 rad/s (Fig. 11)",
        "swing angle beta (deg)",
        "work (J)",
        &energy_series(&beta, &|p| p.beta_deg),
    )?;
    line_chart(
        &out.join("fig12_flip_vs_leg_rate.png"),
        "Flip angle vs leg rate, beta = 60 deg (Fig. 12)",
        "leg joint rate (rad/s)",
        "flip angle (deg)",
        &[
            Series {
                label: "exact model",
                points: rate
                    .iter()
                    .map(|p| (p.leg_rate, p.summary.flip_deg))
                    .collect(),
                markers_only: false,
            },
            Series {
                label: "paper ADAMS (quoted values)",
                points: vec![
                    (8.0, adams::FLIP_RATE_8_DEG),
                    (20.0, adams::FLIP_RATE_20_DEG),
                ],
                markers_only: true,
            },
        ],
    )?;
    line_chart(
        &out.join("fig15_energy_vs_leg_rate.png"),
        "Servo work vs leg rate, beta = 60 deg (Fig. 15)",
        "leg joint rate (rad/s)",
        "work (J)",
        &energy_series(&rate, &|p| p.leg_rate),
    )?;
    let grid_values = |f: &dyn Fn(&FlightSummary) -> f64| -> Vec<Vec<f64>> {
        (0..BETAS_DEG.len())
            .map(|i| {
                (0..LEG_RATES.len())
                    .map(|j| f(&grid[i * LEG_RATES.len() + j].summary))
                    .collect()
            })
            .collect()
    };
    heat_map(
        &out.join("fig16_flip_grid.png"),
        "Flip angle (deg) over swing angle and leg rate (Fig. 16)",
        "swing angle beta (deg)",
        "leg joint rate (rad/s)",
        &BETAS_DEG,
        &LEG_RATES,
        &grid_values(&|s| s.flip_deg),
    )?;
    heat_map(
        &out.join("fig17_energy_grid.png"),
        "Servo work E (J) over swing angle and leg rate (Fig. 17)",
        "swing angle beta (deg)",
        "leg joint rate (rad/s)",
        &BETAS_DEG,
        &LEG_RATES,
        &grid_values(&|s| s.energy.total_j()),
    )?;
    let summary = summary_markdown(&beta, &rate, &held);
    write("summary.md", &summary)?;
    Ok(summary)
}

fn summary_markdown(beta: &[SweepPoint], rate: &[SweepPoint], held: &[f64]) -> String {
    let mut s = String::new();
    let flip = |p: &SweepPoint| p.summary.flip_deg;
    let e = |p: &SweepPoint| p.summary.energy.total_j();
    let b0 = &beta[0];
    let b60 = &beta[6];
    let b90 = &beta[9];
    let (emin_i, _) = beta
        .iter()
        .enumerate()
        .min_by(|a, b| e(a.1).total_cmp(&e(b.1)))
        .expect("non-empty sweep");
    let saving = 1.0 - e(b60) / e(b0);
    let monotone = beta.windows(2).all(|w| flip(&w[1]) > flip(&w[0]));
    let _ = writeln!(s, "# The paper's Section III studies on the exact model\n");
    let _ = writeln!(
        s,
        "Made by `cargo run --release -p policies -- sweep --out results/sweep`. Every point is one release of \
         `docs/model.md` (at rest, belly up, q7 = 60°) with the paper's schedule for (β, ω_L), flown in free \
         fall to 0.65 s with the exact reduced-coordinate solver. CSV files beside this one hold every number.\n"
    );
    let _ = writeln!(s, "## Swing angle β at ω_L = 8 rad/s (Figs. 7 and 11)\n");
    let _ = writeln!(
        s,
        "| β (°) | flip exact (°) | flip, legs held at β (°) | eq. (16) × twist (°) | tilt F (°) | E (J) | W1 (J) | W2 (J) | W7 (J) |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|");
    for (p, h) in beta.iter().zip(held) {
        let en = &p.summary.energy;
        let _ = writeln!(
            s,
            "| {:.0} | {:.2} | {:.2} | {:.2} | {:.2} | {:.3} | {:.3} | {:.3} | {:.3} |",
            p.beta_deg,
            p.summary.flip_deg,
            h,
            eq16_flip_deg(p.beta_deg.to_radians(), PAPER_TWIST_RAD),
            p.summary.tilt_front_deg,
            en.total_j(),
            en.w1_j(),
            en.w2_j(),
            en.w7_j()
        );
    }
    let _ = writeln!(s, "\n## Leg rate ω_L at β = 60° (Figs. 12 and 15)\n");
    let _ = writeln!(
        s,
        "| ω_L (rad/s) | flip (°) | tilt F (°) | E (J) | W1 (J) | W2 (J) | W7 (J) |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|");
    for p in rate {
        let en = &p.summary.energy;
        let _ = writeln!(
            s,
            "| {:.0} | {:.2} | {:.2} | {:.3} | {:.3} | {:.3} | {:.3} |",
            p.leg_rate,
            p.summary.flip_deg,
            p.summary.tilt_front_deg,
            en.total_j(),
            en.w1_j(),
            en.w2_j(),
            en.w7_j()
        );
    }
    let _ = writeln!(s, "\n## Side by side with the paper\n");
    let _ = writeln!(s, "| figure | paper (ADAMS) | exact model |");
    let _ = writeln!(s, "|---|---|---|");
    let _ = writeln!(
        s,
        "| flip, β = 0° → 90° (8 rad/s) | {:.0}° → {:.0}° | {:.1}° → {:.1}° |",
        adams::FLIP_BETA_0_DEG,
        adams::FLIP_BETA_90_DEG,
        flip(b0),
        flip(b90)
    );
    let _ = writeln!(
        s,
        "| flip at β = 60°, 8 rad/s | {:.0}° | {:.2}° |",
        adams::FLIP_BETA_60_DEG,
        flip(b60)
    );
    let _ = writeln!(
        s,
        "| flip, ω_L = 8 → 20 rad/s (β = 60°) | {:.1}° → {:.1}° | {:.2}° → {:.2}° |",
        adams::FLIP_RATE_8_DEG,
        adams::FLIP_RATE_20_DEG,
        flip(&rate[0]),
        flip(&rate[3])
    );
    let _ = writeln!(
        s,
        "| β of lowest E (8 rad/s) | 60° | {:.0}° |",
        beta[emin_i].beta_deg
    );
    let _ = writeln!(
        s,
        "| E at 60° against no swing | {:.1} % lower | {:.1} % {} |",
        100.0 * adams::ENERGY_SAVING_BETA_60,
        100.0 * saving.abs(),
        if saving >= 0.0 { "lower" } else { "higher" }
    );
    let _ = writeln!(
        s,
        "\n## Where the exact model agrees, where it does not, and why\n"
    );
    let _ = writeln!(
        s,
        "- **Trend with β: {}.** The flip {} with the swing angle, from {:.1}° to {:.1}°, as the paper's Fig. 7 and eq. (16) say: retracted legs lower I_s against I, so the counter-rotation about X_a is a larger share of the twist.",
        if monotone { "agrees" } else { "partly agrees" },
        if monotone { "grows monotonically" } else { "mostly grows" },
        flip(b0),
        flip(b90)
    );
    let _ = writeln!(
        s,
        "- **Magnitude: it does not agree.** The paper's schedule does not right the exact model: {:.1}° at the baseline, against 184° in ADAMS. \
         Eqs. (14) and (15) are reproduced to their printed precision (see `fig05_inertia.png`), so the robot is the same; what differs is eq. (1), \
         which keeps only the component of angular momentum along X_a and takes X1 as a principal axis of each half about the robot's centre of mass. \
         The legs hang below the belly, so each half has products of inertia, and the exact momentum balance also turns the robot about its other axes. \
         Even with the legs held at β for the whole twist (the closed form's own assumption) the exact flip is {:.1}° at 60° where eq. (16) gives {:.1}°. \
         The paper's ADAMS robot is the Section III design (resin parts and 52 g servos), not the Section II model, so its numbers are not expected here.",
        flip(b60),
        held[6],
        eq16_flip_deg(60f64.to_radians(), PAPER_TWIST_RAD)
    );
    let _ = writeln!(
        s,
        "- **Leg rate: agrees in kind.** Faster legs change the flip little ({:.2}° → {:.2}° from 8 to 20 rad/s; the paper: 183° → 184.2°) and cost more work in the legs (W2 {:.3} → {:.3} J).",
        flip(&rate[0]),
        flip(&rate[3]),
        rate[0].summary.energy.w2_j(),
        rate[3].summary.energy.w2_j()
    );
    let _ = writeln!(
        s,
        "- **Energy.** The exact E is the mechanical work of the servos, ∫|τ q̇| dt with none recovered; the paper's eqs. (17)-(18) multiply a nominal rate by ∫T dt instead, so only trends compare. \
         Here the lowest E over β is at {:.0}°, and E at 60° is {:.1} % {} than with no swing (paper: lowest at 60°, 31.1 % lower). \
         Swinging the legs costs their own work W2 and, counted without recovery, the braking of every move; the twist work W1 it saves is smaller than that.",
        beta[emin_i].beta_deg,
        100.0 * saving.abs(),
        if saving >= 0.0 { "lower" } else { "higher" }
    );
    let _ = writeln!(
        s,
        "\nPlots: `fig04_turning_rate.png`, `fig05_inertia.png`, `fig07_flip_vs_beta.png`, `fig11_energy_vs_beta.png`, \
         `fig12_flip_vs_leg_rate.png`, `fig15_energy_vs_leg_rate.png`, `fig16_flip_grid.png`, `fig17_energy_grid.png`."
    );
    s
}
