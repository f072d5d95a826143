//! The convergence of three ways to search for the cheapest table with both
//! tilts within 1° on the model's 2 m drop, the same budget and seed each:
//! `cargo run --release -p studies --bin optimize_convergence -- [EVALS] [SEED] [OUT_DIR]`
//! (default 400000, 0, studies/optimize_convergence). Writes `convergence.csv` (method,
//! evaluations, best cost in J, where the best changes) and `convergence.png` there.
use cat_env::{Release, RobotModel, ServoTable};
use cat_policies::optimize::{optimize_from_nothing, optimize_table, OptimizeConfig};
use cat_policies::plot::{line_chart, Series};
use cat_policies::search::{tune_paper, TuneConfig};
use std::path::PathBuf;
use std::time::Instant;

fn main() -> anyhow::Result<()> {
    let arg = |i: usize, d: &str| std::env::args().nth(i).unwrap_or(d.into());
    let evals: usize = arg(1, "400000").parse()?;
    let seed: u64 = arg(2, "0").parse()?;
    let out = PathBuf::from(arg(3, "studies/optimize_convergence"));
    let model = RobotModel::paper();
    let cfg = OptimizeConfig {
        tilt_deg: 1.0,
        evals,
        period_s: 0.02,
        seed,
        max_step_s: cat_env::flight::DEFAULT_MAX_STEP_S,
        release: Release::paper(),
        land: false,
        delay_s: 0.0,
    };
    // (method, convergence, final E in J, wall s)
    type Curve = (&'static str, Vec<(usize, f64)>, f64, f64);
    let mut curves: Vec<Curve> = Vec::new();

    let t = Instant::now();
    let tuned = tune_paper(
        &model,
        &TuneConfig {
            tilt_deg: 1.0,
            seed,
            ..TuneConfig::default()
        },
    )?;
    let rest = OptimizeConfig {
        evals: evals - tuned.evaluations,
        ..cfg
    };
    let polished = optimize_table(&model, &tuned.table, &rest)?;
    let mut c = tuned.convergence.clone();
    let (n0, last) = (tuned.evaluations, c.last().map_or(f64::INFINITY, |p| p.1));
    c.extend(
        polished
            .convergence
            .iter()
            .map(|&(n, v)| (n0 + n, v.min(last))),
    );
    let e = polished.summary.energy.total_j();
    curves.push((
        "tune-paper, then the whole table (the old default)",
        c,
        e,
        t.elapsed().as_secs_f64(),
    ));

    let t = Instant::now();
    let still = ServoTable::new(vec![0.0], vec![[0.0; 5]])?;
    let f = optimize_table(&model, &still, &cfg)?;
    let e = f.summary.energy.total_j();
    curves.push((
        "the whole table, from still servos",
        f.convergence,
        e,
        t.elapsed().as_secs_f64(),
    ));

    let t = Instant::now();
    let f = optimize_from_nothing(&model, &cfg)?;
    let e = f.summary.energy.total_j();
    curves.push((
        "restarts on smooth tables, then the whole table (now)",
        f.convergence,
        e,
        t.elapsed().as_secs_f64(),
    ));

    std::fs::create_dir_all(&out)?;
    let mut csv = String::from("method,evaluations,best_cost_j\n");
    for (name, c, e, secs) in &curves {
        println!("{name}: final E {e:.4} J in {secs:.1} s");
        // The points where the best changes, and the last one.
        for (k, (n, v)) in c.iter().enumerate() {
            if k == 0 || k + 1 == c.len() || *v != c[k - 1].1 {
                csv.push_str(&format!("\"{name}\",{n},{v}\n"));
            }
        }
    }
    cat_env::io::write_atomic(&out.join("convergence.csv"), csv.as_bytes())?;
    // About 150 points a curve, costs above 4 J cut off.
    let series: Vec<Series> = curves
        .iter()
        .map(|(name, c, _, _)| Series {
            label: name,
            points: c
                .iter()
                .step_by((c.len() / 150).max(1))
                .filter(|p| p.1 <= 4.0)
                .map(|&(n, v)| (n as f64, v))
                .collect(),
            markers_only: false,
        })
        .collect();
    line_chart(
        &out.join("convergence.png"),
        &format!("Best cost (E, J, plus 0.5 J per degree missed) against evaluations, seed {seed}"),
        "release evaluations",
        "best cost (J)",
        &series,
    )?;
    Ok(())
}
