use cat_policies::*;
use cat_env::*;
use cat_env::nalgebra::*;
fn main() {
    let model = RobotModel::paper();
    let mp = cat_env::dynamics::MassProperties::new(&model);
    let table = ServoTable::new(vec![0.0, 0.07, 0.2, 0.31], vec![[3.0,-4.0,12.0,2.0,-5.0],[-6.0,7.0,-3.0,-9.0,8.0],[1.0,1.0,14.0,-3.0,2.0],[0.0;5]]).unwrap();
    let mut f = Flight::new(&model, &Release::paper(), FlightConfig{max_step_s:1e-4, ground:false}).unwrap();
    let dt = 1e-5;
    for target in [0.05, 0.15, 0.25, 0.35] {
        rollout::drive_table(&mut f, &table, target - dt).unwrap();
        let mut a = f.clone(); rollout::drive_table(&mut a, &table, target).unwrap();
        let mut b = a.clone(); rollout::drive_table(&mut b, &table, target + dt).unwrap();
        let mut l = Vector3::zeros();
        let xc = a.com_position_at(a.time_s());
        for i in 0..4 {
            let r0 = f.body_rotation(i); let r2 = b.body_rotation(i);
            let dr = Rotation3::from_matrix_unchecked(r2 * r0.transpose());
            let w = dr.scaled_axis() / (2.0*dt);
            let v = (b.body_position(i) - f.body_position(i)) / (2.0*dt);
            let vc = (b.com_position_at(b.time_s()) - f.com_position_at(f.time_s()))/(2.0*dt);
            let r1 = a.body_rotation(i);
            let inertia = r1 * Matrix3::from_diagonal(&mp.inertia_body[i]) * r1.transpose();
            l += mp.mass[i] * (a.body_position(i) - xc).cross(&(v - vc)) + inertia * w;
        }
        println!("t={target} |L_fd|={:.3e}  omega_S={:.3}  KE={:.4}", l.norm(), a.base_angular_velocity_world().norm(), a.kinetic_energy());
        f = b;
    }
}
