//! What the commands print: tables for the terminal, and the JSON's
//! learned-policy fields.

use anyhow::Result;
use cat_env::landing::LandingReport;
use cat_policies::evaluate::{Distribution, EvalStats, LandingStats};
use cat_policies::report::EvalReport;
use cat_policies::search::Found;

/// Print `v` as pretty JSON, with its provenance (`cat_policies::provenance`).
pub fn print_json(mut v: serde_json::Value) -> Result<()> {
    v["provenance"] = cat_policies::provenance();
    println!("{}", serde_json::to_string_pretty(&v)?);
    Ok(())
}

/// The distribution of many releases as a readable table.
pub fn stats_table(s: &EvalStats) -> String {
    let out = format!(
        "{} releases: flight success (10 deg) {:.1} %, landing-ready {:.1} %\n{:<18} {:>10} {:>10} {:>10} {:>10}\n",
        s.episodes,
        100.0 * s.flight_success_rate,
        100.0 * s.landing_ready_rate,
        "",
        "mean",
        "p5",
        "p95",
        "worst"
    );
    out + &distribution_rows(&[
        ("flip (deg)", s.flip_deg),
        ("tilt front (deg)", s.tilt_front_deg),
        ("tilt back (deg)", s.tilt_back_deg),
        ("E (J)", s.energy_j),
        ("W1 (J)", s.w1_j),
        ("W2 (J)", s.w2_j),
        ("W7 (J)", s.w7_j),
        ("touch-down (s)", s.touchdown_s),
    ])
}

/// One row per figure: its mean, 5th and 95th percentiles and worst.
pub fn distribution_rows(rows: &[(&str, Distribution)]) -> String {
    rows.iter()
        .map(|(name, d)| {
            format!(
                "{name:<18} {:>10.3} {:>10.3} {:>10.3} {:>10.3}\n",
                d.mean, d.p5, d.p95, d.max
            )
        })
        .collect()
}

/// Print a search's best: the eval figures, whether it meets the bound, and
/// (for tune-paper) its parameters.
pub fn print_found<S>(
    best: &Found<S>,
    tilt: f64,
    json: bool,
    parameters: Option<serde_json::Value>,
    landing: Option<&cat_env::LandingReport>,
) -> Result<()> {
    let report = EvalReport::from(&best.summary);
    if json {
        let mut v = serde_json::to_value(report)?;
        if let Some(p) = parameters {
            v["parameters"] = p;
        }
        if let Some(l) = landing {
            v["landing"] = serde_json::to_value(l)?;
        }
        v["feasible"] = best.feasible.into();
        v["tilt_bound_deg"] = tilt.into();
        v["evaluations"] = best.evaluations.into();
        print_json(v)?;
    } else {
        print!("{}", report.to_table());
        println!(
            "meets the {tilt} deg bound: {} ({} evaluations)",
            best.feasible, best.evaluations
        );
        if let Some(l) = landing {
            println!(
                "landed in rapier3d for {:.1} s: {}, rest tilts {:.1}°/{:.1}°",
                l.duration_s,
                if l.on_feet {
                    "on its feet"
                } else {
                    "not on its feet"
                },
                l.rest_tilt_front_deg,
                l.rest_tilt_back_deg
            );
        }
    }
    Ok(())
}

/// Many landings as a readable table.
pub fn landing_stats_table(l: &LandingStats) -> String {
    let f = l.failures;
    let mut out = format!(
        "landings (rapier3d): on its feet {:.1} %, at rest {:.1} %\n  not on its feet: {} still moving, {} on its back, {} on its side, {} never touched down, {} diverged\n",
        100.0 * l.on_feet_rate,
        100.0 * l.at_rest_rate,
        f.still_moving,
        f.on_its_back,
        f.on_its_side,
        f.no_touchdown,
        f.diverged
    );
    if f.diverged > 0 {
        out += "  rapier blew up on the diverged ones: --landing-substeps or a lower --landing-contact-hz avoids it\n";
    }
    out + &distribution_rows(&[
        ("rest tilt F (deg)", l.rest_tilt_front_deg),
        ("rest tilt B (deg)", l.rest_tilt_back_deg),
        ("peak force (N)", l.peak_force_n),
        ("E after (J)", l.energy_after_touchdown_j),
    ])
}

/// The landing's outcome as a table for the terminal.
pub fn landing_table(r: &LandingReport) -> String {
    let slip: Vec<String> = r
        .joint_slip_rad
        .iter()
        .zip(cat_env::flight::JOINT_NAMES)
        .map(|(s, n)| format!("{n} {:.1}°", s.to_degrees()))
        .collect();
    format!(
        "landing (rapier3d, {:.2} s at {:.3} ms steps)\n  first contact        {}\n  peak ground force    {:.0} N (5 ms mean)\n  on its feet          {}\n  at rest              {}\n  rest tilt F / B      {:.1}° / {:.1}°\n  joint slip           {}\n  servo work after     {:.3} J\n  kinetic energy left  {:.2e} J\n",
        r.duration_s,
        r.step_s * 1e3,
        r.first_contact,
        r.peak_force_n,
        r.on_feet,
        r.at_rest,
        r.rest_tilt_front_deg,
        r.rest_tilt_back_deg,
        slip.join(", "),
        r.energy_after_touchdown_j,
        r.kinetic_energy_end_j,
    )
}

/// `v` with a learned policy's `"actor_inputs"`: the observation elements
/// its actor reads, by name, each tagged `[sensor]`, `[estimate]` or
/// `[privileged]` (a canonical policy's release side last).
pub fn with_actor_inputs(
    mut v: serde_json::Value,
    meta: Option<&cat_policies::checkpoint::CheckpointMeta>,
) -> serde_json::Value {
    if let (Some(m), serde_json::Value::Object(o)) = (meta, &mut v) {
        o.insert("actor_inputs".into(), m.firmware_input_names().into());
    }
    v
}
