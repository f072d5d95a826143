//! Building the robot: the five servo joints' layout at the reference shape,
//! the six rapier bodies (ten with a landing gear: its four feet, each on a
//! prismatic joint along its leg) with the model's exact mass properties, their
//! colliders, and the multibody's free root and revolute joints.

use super::{LandingError, RapierRobot, RapierRobotConfig, BACK_YOKE, FRONT_YOKE};
use crate::dynamics::{MassProperties, ShapeFrame, ShapeMotion, BACK, FRONT};
use crate::flight::Flight;
use crate::model::RobotModel;
use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, UnitQuaternion, Vector3};
use rapier3d_f64::prelude as rp;

/// The servo joints, order of [`crate::flight::JOINT_NAMES`]: (parent, child, axis in S and
/// pivot in S at the reference shape q = 0). The axis is the one about which a
/// positive joint angle turns the child relative to the parent.
fn joint_layout(mp: &MassProperties) -> [(usize, usize, Vector3<f64>, Vector3<f64>); 5] {
    let (h, r, rr) = (mp.torso_length, mp.leg_radius, mp.torso_radius);
    [
        // servo 2: d_F = −cos q z_F + sin q x_F turns about −y_F.
        (FRONT, 2, -Vector3::y(), Vector3::new(h - r, 0.0, -(rr + r))),
        // servo 3: the mirror image on B, whose y is −y_S at q = 0.
        (
            BACK,
            3,
            Vector3::y(),
            Vector3::new(-(h - r), 0.0, -(rr + r)),
        ),
        // servo 5: F is Yf turned by q5 about +e_F, so Yf turns about −e_F relative to F.
        (FRONT, FRONT_YOKE, -Vector3::x(), Vector3::zeros()),
        // servo 7: Yb relative to Yf turns about −y_S by q7.
        (FRONT_YOKE, BACK_YOKE, -Vector3::y(), Vector3::zeros()),
        // servo 9: B is Yb turned by q9 about −e_B (= +x_S at q = 0).
        (BACK_YOKE, BACK, Vector3::x(), Vector3::zeros()),
    ]
}

/// Insertion order of the joints from the root F outward (indices into
/// [`crate::flight::JOINT_NAMES`]): servos 5, 7, 9, then the legs 2 and 3.
const INSERT_ORDER: [usize; 5] = [2, 3, 4, 0, 1];

/// Insert a joint of the multibody; its child's link id.
fn insert_joint(
    joints: &mut rp::MultibodyJointSet,
    parent: rp::RigidBodyHandle,
    child: rp::RigidBodyHandle,
    data: rp::GenericJoint,
) -> Result<usize, LandingError> {
    joints
        .insert(parent, child, data, true)
        .ok_or_else(|| LandingError::Config("rapier refused a joint".into()))?;
    Ok(joints.rigid_body_link(child).expect("inserted").id)
}

/// A joint of kind `mask` from body `parent` to body `child` at `point` (S,
/// the reference pose), its x axis along `axis`: frame 1 in the parent and
/// frame 2 in the child are the same world frame at the reference pose, and
/// the two bodies do not collide. Returns the joint and its two frames.
fn joint_at(
    ref_pose: &[Isometry3<f64>],
    (parent, child): (usize, usize),
    point: &Vector3<f64>,
    axis: &Vector3<f64>,
    mask: rp::JointAxesMask,
) -> (rp::GenericJoint, Isometry3<f64>, Isometry3<f64>) {
    let joint_in_s = Isometry3::from_parts((*point).into(), frame_with_x(axis));
    let frame1 = ref_pose[parent].inverse() * joint_in_s;
    let frame2 = ref_pose[child].inverse() * joint_in_s;
    let mut data = rp::GenericJoint::new(mask);
    data.set_local_frame1(frame1)
        .set_local_frame2(frame2)
        .set_contacts_enabled(false);
    (data, frame1, frame2)
}

/// A rotation whose x axis is `axis` (unit).
fn frame_with_x(axis: &Vector3<f64>) -> UnitQuaternion<f64> {
    let x = axis.normalize();
    let helper = if x.z.abs() < 0.9 {
        Vector3::z()
    } else {
        Vector3::y()
    };
    let y = helper.cross(&x).normalize();
    let z = x.cross(&y);
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(Matrix3::from_columns(
        &[x, y, z],
    )))
}

impl RapierRobot {
    /// Build the robot at shape `q` (rad, order of [`crate::flight::JOINT_NAMES`]), with the front
    /// half's centre of mass at `front_position` and axes `front_rotation` (world),
    /// at rest.
    pub fn new(
        model: &RobotModel,
        cfg: RapierRobotConfig,
        front_rotation: &Matrix3<f64>,
        front_position: &Vector3<f64>,
        q: &[f64; 5],
    ) -> Result<Self, LandingError> {
        let rest = (Vector3::zeros(), Vector3::zeros(), [0.0; 5]);
        Self::with_state(model, cfg, (front_rotation, front_position, q), rest)
    }

    /// The robot in a given state: `pose` is the front half's rotation and
    /// centre of mass (world) and the joint angles; `motion` the front half's
    /// velocity and angular velocity (world) and the joint rates (as
    /// [`RapierRobot::set_state`]).
    fn with_state(
        model: &RobotModel,
        cfg: RapierRobotConfig,
        pose: (&Matrix3<f64>, &Vector3<f64>, &[f64; 5]),
        motion: (Vector3<f64>, Vector3<f64>, [f64; 5]),
    ) -> Result<Self, LandingError> {
        let (front_rotation, front_position, q) = pose;
        model
            .validate()
            .map_err(|e| LandingError::Config(e.to_string()))?;
        if !(cfg.dt_s > 0.0 && cfg.dt_s.is_finite()) {
            return Err(LandingError::Config(format!(
                "dt_s must be > 0, got {}",
                cfg.dt_s
            )));
        }
        if !(cfg.yoke_mass_kg > 0.0 && cfg.yoke_mass_kg.is_finite()) {
            return Err(LandingError::Config(format!(
                "yoke_mass_kg must be > 0 (rapier needs mass on every link), got {}",
                cfg.yoke_mass_kg
            )));
        }
        if !(cfg.contact_hz > 0.0 && cfg.contact_hz.is_finite()) {
            return Err(LandingError::Config(format!(
                "contact_hz must be > 0, got {}",
                cfg.contact_hz
            )));
        }
        if cfg.solver_iterations == 0 {
            return Err(LandingError::Config("solver_iterations must be ≥ 1".into()));
        }
        if !(cfg.friction >= 0.0 && cfg.restitution >= 0.0 && cfg.restitution <= 1.0) {
            return Err(LandingError::Config(
                "friction must be ≥ 0 and restitution in [0, 1]".into(),
            ));
        }
        let mp = MassProperties::new(model);
        // Reference poses in S (O at the origin) at q = 0.
        let reference = ShapeFrame::new(&mp, &ShapeMotion::default());
        let n_bodies = if model.gear.is_some() { 10 } else { 6 };
        let mut ref_pose = vec![Isometry3::identity(); n_bodies];
        for (i, b) in reference.bodies.iter().enumerate() {
            ref_pose[i] = Isometry3::from_parts(
                b.com.into(),
                UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(b.rot)),
            );
        }
        ref_pose[BACK_YOKE] = Isometry3::rotation(Vector3::z() * std::f64::consts::PI);

        let yoke_inertia = super::yoke_inertia(cfg.yoke_mass_kg);
        let mut mass = vec![cfg.yoke_mass_kg; n_bodies];
        let mut inertia = vec![Vector3::repeat(yoke_inertia); n_bodies];
        mass[..4].copy_from_slice(&mp.mass);
        inertia[..4].copy_from_slice(&mp.inertia_body);
        // With a gear, each leg body is the legs and the crossbar, and each
        // foot a body of its own: together, the flight's rigid leg pair.
        let mut foot_layout = Vec::new();
        if let Some(g) = &model.gear {
            let carrier = crate::gear::legs_and_crossbar(model, g);
            let i_f = crate::gear::foot_inertia(g);
            for (k, leg) in [2usize, 3].into_iter().enumerate() {
                let b = &reference.bodies[leg];
                let down = -b.rot.column(2).into_owned();
                let pivot = reference.pivots[k];
                ref_pose[leg].translation = (pivot + carrier.com_from_pivot_m * down).into();
                mass[leg] = carrier.mass_kg;
                inertia[leg] = Vector3::from(carrier.inertia);
                for (s, side) in [-1.0, 1.0].into_iter().enumerate() {
                    let body = super::FOOT_BODIES[2 * k + s];
                    let centre = pivot
                        + g.foot_reach_m(mp.leg_length) * down
                        + side * g.foot_offset_m * b.rot.column(1);
                    ref_pose[body] = Isometry3::from_parts(centre.into(), ref_pose[leg].rotation);
                    mass[body] = g.foot_mass_kg;
                    inertia[body] = Vector3::repeat(i_f);
                    foot_layout.push((leg, body, b.rot.column(2).into_owned(), centre));
                }
            }
        }

        let mut bodies = rp::RigidBodySet::new();
        let mut colliders = rp::ColliderSet::new();
        let front_pose = Isometry3::from_parts(
            (*front_position).into(),
            UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(
                *front_rotation,
            )),
        );
        let handles: Vec<rp::RigidBodyHandle> = (0..n_bodies)
            .map(|i| {
                // Every body starts where the front's pose puts the reference; forward
                // kinematics places the others.
                let pose = front_pose * ref_pose[FRONT].inverse() * ref_pose[i];
                let rb = rp::RigidBodyBuilder::dynamic()
                    .pose(pose)
                    .additional_mass_properties(rp::MassProperties::new(
                        Point3::origin(),
                        mass[i],
                        inertia[i],
                    ))
                    .linear_damping(0.0)
                    .angular_damping(0.0)
                    .can_sleep(false)
                    .build();
                bodies.insert(rb)
            })
            .collect();

        let robot_groups = rp::InteractionGroups::new(rp::Group::GROUP_1, rp::Group::GROUP_2);
        let ground_groups = rp::InteractionGroups::new(rp::Group::GROUP_2, rp::Group::GROUP_1);
        let mut collider_body = Vec::new();
        let y_to_x = Isometry3::rotation(Vector3::z() * -std::f64::consts::FRAC_PI_2);
        let y_to_z = Isometry3::rotation(Vector3::x() * std::f64::consts::FRAC_PI_2);
        let material = |b: rp::ColliderBuilder| {
            b.density(0.0)
                .friction(cfg.friction)
                .restitution(cfg.restitution)
                .collision_groups(robot_groups)
        };
        for i in [FRONT, BACK] {
            let c = material(
                rp::ColliderBuilder::cylinder(0.5 * mp.torso_length, mp.torso_radius)
                    .position(y_to_x),
            );
            let h = colliders.insert_with_parent(c, handles[i], &mut bodies);
            collider_body.push((h, i));
        }
        let side = mp.torso_radius - mp.leg_radius;
        // The legs' own centre in the leg body's frame (its origin is the
        // body's centre of mass, which a gear moves toward the tips).
        let legs_centre_z = match &model.gear {
            None => 0.0,
            Some(g) => {
                crate::gear::legs_and_crossbar(model, g).com_from_pivot_m - 0.5 * mp.leg_length
            }
        };
        for i in [2, 3] {
            for s in [-1.0, 1.0] {
                // Leg frames: z along −d, y the pivot axis, the two legs at ±(R − r) y.
                let pose = Isometry3::translation(0.0, s * side, legs_centre_z) * y_to_z;
                let c = material(
                    rp::ColliderBuilder::cylinder(0.5 * mp.leg_length, mp.leg_radius)
                        .position(pose),
                );
                let h = colliders.insert_with_parent(c, handles[i], &mut bodies);
                collider_body.push((h, i));
            }
        }
        let mut foot_colliders = Vec::new();
        if let Some(g) = &model.gear {
            for &(leg, body, _, _) in &foot_layout {
                let c = material(rp::ColliderBuilder::ball(g.foot_radius_m));
                let h = colliders.insert_with_parent(c, handles[body], &mut bodies);
                // A foot on the ground is its leg's touch.
                collider_body.push((h, leg));
                foot_colliders.push(h);
            }
            let carrier = crate::gear::legs_and_crossbar(model, g);
            for leg in [2, 3] {
                // The crossbar across the tips, along the leg body's y.
                let tip = carrier.com_from_pivot_m - mp.leg_length;
                let c = material(
                    rp::ColliderBuilder::capsule_y(
                        g.foot_offset_m,
                        crate::flight::CROSSBAR_RADIUS_M,
                    )
                    .translation(Vector3::new(0.0, 0.0, tip)),
                );
                let h = colliders.insert_with_parent(c, handles[leg], &mut bodies);
                collider_body.push((h, leg));
            }
        }
        let ground = cfg.ground.then(|| {
            let c = rp::ColliderBuilder::cuboid(100.0, 100.0, 1.0)
                .translation(Vector3::new(0.0, 0.0, -1.0))
                .friction(cfg.friction)
                .restitution(cfg.restitution)
                .collision_groups(ground_groups)
                .build();
            colliders.insert(c)
        });

        let mut multibody_joints = rp::MultibodyJointSet::new();
        let layout = joint_layout(&mp);
        let mut joints = [(0, 0, Isometry3::identity(), Isometry3::identity(), 0); 5];
        for &j in &INSERT_ORDER {
            let (parent, child, axis, pivot) = layout[j];
            let (mut data, frame1, frame2) = joint_at(
                &ref_pose,
                (parent, child),
                &pivot,
                &axis,
                rp::JointAxesMask::LOCKED_REVOLUTE_AXES,
            );
            let range = model.joint_ranges()[j];
            if range[0].is_finite() && range[1].is_finite() {
                data.set_limits(rp::JointAxis::AngX, range);
            }
            let link = insert_joint(&mut multibody_joints, handles[parent], handles[child], data)?;
            joints[j] = (parent, child, frame1, frame2, link);
        }
        // The bodies' mass properties are the ones set above, the colliders
        // carrying none; until rapier recomputes them, a body whose colliders
        // sit off its centre (the gear's legs) has its centre of mass on a
        // collider, and the velocities set from the flight would be that
        // point's.
        if model.gear.is_some() {
            for &h in &handles {
                bodies[h].recompute_mass_properties_from_colliders(&colliders);
            }
        }
        let mut feet = Vec::new();
        for &(leg, body, axis, centre) in &foot_layout {
            let gear = model.gear.expect("feet come with a gear");
            // x along +z_L: a positive coordinate pushes the foot in.
            let (mut data, frame1, frame2) = joint_at(
                &ref_pose,
                (leg, body),
                &centre,
                &axis,
                rp::JointAxesMask::LOCKED_PRISMATIC_AXES,
            );
            data.set_limits(rp::JointAxis::LinX, [0.0, gear.travel_m]);
            let link = insert_joint(&mut multibody_joints, handles[leg], handles[body], data)?;
            feet.push(super::FootJoint {
                leg,
                body,
                frame1,
                frame2,
                link,
            });
        }
        let mut params = rp::IntegrationParameters {
            dt: cfg.dt_s,
            ..Default::default()
        };
        params.num_solver_iterations = cfg.solver_iterations;
        params.contact_natural_frequency = cfg.contact_hz;
        let mut robot = RapierRobot {
            bodies,
            colliders,
            impulse_joints: rp::ImpulseJointSet::new(),
            multibody_joints,
            islands: rp::IslandManager::new(),
            broad_phase: rp::DefaultBroadPhase::new(),
            narrow_phase: rp::NarrowPhase::new(),
            ccd: rp::CCDSolver::new(),
            pipeline: rp::PhysicsPipeline::new(),
            params,
            gravity: Vector3::zeros(),
            handles,
            mass,
            inertia,
            joints,
            feet,
            angles: [0.0; 5],
            collider_body,
            foot_colliders,
            ground,
            cfg,
            model: *model,
            time: 0.0,
        };
        robot.multibody_mut().damping_mut().fill(0.0);
        let (v, w, qd) = motion;
        robot.set_state(front_rotation, front_position, q, &v, &w, &qd);
        Ok(robot)
    }

    /// The rapier robot in the exact flight's state: every body's pose and
    /// velocity, the joint angles and rates. Gravity is the flight's.
    pub fn from_flight(flight: &Flight, cfg: RapierRobotConfig) -> Result<Self, LandingError> {
        let mut robot = RapierRobot::with_state(
            flight.model(),
            cfg,
            (
                &flight.body_rotation(FRONT),
                &flight.body_position(FRONT),
                &flight.joint_angles(),
            ),
            (
                flight.body_velocity_world(FRONT),
                flight.body_angular_velocity_world(FRONT),
                flight.joint_rates(),
            ),
        )?;
        robot.gravity = Vector3::new(0.0, 0.0, -flight.gravity_m_s2());
        Ok(robot)
    }
}
