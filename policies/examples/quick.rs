use cat_env::table::{fly_table, Ending};
use cat_policies::*;
fn main() {
    let model = cat_env::RobotModel::paper();
    let table = PaperSchedule::baseline().to_table().unwrap();
    for h in [10e-3, 5e-3, 2.5e-3, 1.25e-3, 0.625e-3, 0.1e-3] {
        let t0 = std::time::Instant::now();
        let (s, f) = fly_table(
            &model,
            &cat_env::Release::paper(),
            &table,
            Ending::FreeFall { time_s: 0.65 },
            h,
        )
        .unwrap();
        let dt = t0.elapsed();
        println!("h={h:e} flip={:.9} tiltF={:.6} tiltB={:.6} E={:.6} W1={:.6} W2={:.6} W7={:.6} signed={:.3e} dKE={:.3e} maxL={:.2e} t={:?} joints={:?}",
            s.flip_deg, s.tilt_front_deg, s.tilt_back_deg, s.energy.total_j(), s.energy.w1_j(), s.energy.w2_j(), s.energy.w7_j(),
            s.energy.signed_total_j(), f.kinetic_energy() - f.initial_kinetic_energy(), s.max_angular_momentum, dt, s.joints_rad);
    }
    let (s, _) = fly_table(
        &model,
        &cat_env::Release::paper(),
        &table,
        Ending::DROP,
        2.5e-3,
    )
    .unwrap();
    println!("drop: {:?}", s);
}
