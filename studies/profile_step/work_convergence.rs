//! How the servo work's quadrature converges with the RK4 step, on a spinning
//! release: the signed work against the change of kinetic energy (equal by
//! the work-energy theorem), and the absolute work E against a 0.1 ms run.
//! `cargo run --release -p studies --bin work_convergence`.
use cat_env::nalgebra::{UnitQuaternion, Vector3};
use cat_env::{Flight, FlightConfig, Release, RobotModel};

fn main() {
    let model = RobotModel::paper();
    let mut release = Release::paper();
    release.spin_rad_s = Vector3::new(0.6, -0.4, 0.8);
    release.attitude = UnitQuaternion::from_euler_angles(3.0, 0.3, -0.2);
    release.shape_rad = [0.3, 0.7, 0.5, 1.2, -0.4];
    let cfg = FlightConfig {
        ground: false,
        ..FlightConfig::default()
    };
    // Every servo at its own rate, changed every 20 ms as a policy would.
    let commands = |k: usize| -> [f64; 5] {
        std::array::from_fn(|j| 12.0 * ((k * 7 + j * 3) as f64 * 0.9).sin())
    };
    let run = |h: f64| {
        let mut f = Flight::new(&model, &release, cfg).expect("release");
        f.set_max_step(h).expect("step");
        for k in 0..25 {
            f.set_servo_rates(&commands(k)).expect("rates");
            f.advance(0.02);
        }
        let d_ke = f.kinetic_energy() - f.initial_kinetic_energy();
        (f.energy().signed_total_j() - d_ke, f.energy().total_j())
    };
    let (_, e_ref) = run(1e-4);
    println!("| RK4 step | signed work − ΔT, J | E − E(0.1 ms), J |");
    println!("|---|---|---|");
    for h in [10e-3, 5e-3, 2.5e-3, 1.25e-3] {
        let (signed_err, e) = run(h);
        println!(
            "| {:.2} ms | {:.3e} | {:.3e} |",
            h * 1e3,
            signed_err,
            e - e_ref
        );
    }
}
