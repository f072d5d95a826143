//! # rapier_robot: the robot as a rapier3d multibody
//!
//! The exact solver of [`crate::flight`] owns the flight; contact is what
//! rapier3d is for. This module builds the robot of `docs/model.md` as a
//! rapier multibody (reduced coordinates: a free root and five revolute servo
//! joints), and reads and writes its state. [`crate::landing`] uses it to
//! simulate the impact and what follows.
//!
//! * Bodies: the front half F is the multibody's free root; the yokes Yf, Yb
//!   sit at the waist point O. Each body's rapier frame is the body frame of
//!   [`crate::dynamics`] with its origin at the centre of mass, and its mass
//!   properties are the exact ones (set directly, colliders have no density).
//! * Yokes: the model's yokes are massless. rapier needs mass on every link;
//!   [`RapierRobotConfig::yoke_mass_kg`] is 1e-7 kg for flight comparisons
//!   (the model's allowance) and 0.052 kg for landings (the paper's servo mass:
//!   with near-massless yokes a stiff servo chain rings at impact).
//! * Colliders: the torso halves are solid cylinders, each leg pair two
//!   cylinders; they collide with the ground only (the model ignores
//!   self-collision). Friction and restitution are [`RapierRobotConfig`]'s.
//! * Damping: rapier gives every free angular degree of freedom of a multibody
//!   a default damping of 0.1, the free root included: an external torque on a
//!   falling robot. It is zeroed ([`RapierRobot::damping`] shows it).
//! * Frames: world z up, as the flight's. Body indices 0..4 are
//!   [`crate::dynamics::BODY_NAMES`]; [`FRONT_YOKE`] and [`BACK_YOKE`] follow.
//!
//! ## Rapier as a second opinion on the flight
//! [`RapierRobot::fly_prescribed`] drives the joints with rapier's own velocity
//! motors along an exact shape trajectory, so rapier integrates the attitude
//! with its first-order multibody solver: the flip angle it gives is an
//! independent check of [`crate::flight`] (see `tests/landing.rs`).

use crate::dynamics::{MassProperties, ShapeFrame, ShapeMotion, BACK, FRONT};
use crate::flight::{Flight, FlightConfig, Release};
use crate::metrics::{belly_normal, tilt_deg, FlipTracker};
use crate::model::RobotModel;
use crate::table::{drive_table, ServoTable};
use nalgebra::{DVector, Isometry3, Matrix3, Matrix5, Point3, Rotation3, UnitQuaternion, Vector3};
use rapier3d_f64::prelude as rp;
use serde::{Deserialize, Serialize};

/// rapier body index of the front yoke Yf (after the four of [`BODY_NAMES`]).
pub const FRONT_YOKE: usize = 4;
/// rapier body index of the back yoke Yb.
pub const BACK_YOKE: usize = 5;
/// rapier's step: its default 60 Hz frame.
pub const RAPIER_FRAME_S: f64 = 1.0 / 60.0;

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

/// Wrap an angle to (−π, π].
fn wrap_pi(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    a - t * ((a + std::f64::consts::PI) / t).floor()
}

/// How the rapier robot is built.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RapierRobotConfig {
    /// Mass of each yoke, at O, kg. The model's yokes are massless; ≤ 1e-7 kg
    /// leaves the flight unchanged (docs/model.md), 0.052 kg is the paper's servo.
    pub yoke_mass_kg: f64,
    /// rapier's step, s.
    pub dt_s: f64,
    /// rapier's solver iterations per step (motors and contacts).
    pub solver_iterations: usize,
    /// Whether there is a ground at z = 0.
    pub ground: bool,
    /// Coulomb friction coefficient between the robot and the ground.
    pub friction: f64,
    /// Restitution of the robot-ground contact (0: no bounce).
    pub restitution: f64,
}

impl Default for RapierRobotConfig {
    fn default() -> Self {
        RapierRobotConfig {
            yoke_mass_kg: 1e-7,
            dt_s: RAPIER_FRAME_S / 16.0,
            solver_iterations: 4,
            ground: false,
            friction: 0.8,
            restitution: 0.0,
        }
    }
}

/// Why rapier could not run.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum LandingError {
    #[error("invalid landing config: {0}")]
    Config(String),
    #[error("the flight has not touched down: nothing to land")]
    NotTouchedDown,
    #[error("rapier diverged at t = {time_s:.4} s after touch-down ({what}): try more substeps")]
    Diverged { time_s: f64, what: String },
    #[error(transparent)]
    Flight(crate::flight::FlightError),
}

/// A servo joint in rapier: parent and child body, frame 1 (in the parent),
/// frame 2 (in the child), and its multibody link id.
type ServoJoint = (usize, usize, Isometry3<f64>, Isometry3<f64>, usize);

/// The robot as a rapier multibody, with the world it falls in.
pub struct RapierRobot {
    bodies: rp::RigidBodySet,
    colliders: rp::ColliderSet,
    impulse_joints: rp::ImpulseJointSet,
    multibody_joints: rp::MultibodyJointSet,
    islands: rp::IslandManager,
    broad_phase: rp::DefaultBroadPhase,
    narrow_phase: rp::NarrowPhase,
    ccd: rp::CCDSolver,
    pipeline: rp::PhysicsPipeline,
    params: rp::IntegrationParameters,
    gravity: Vector3<f64>,
    /// F, B, Lf, Lb, Yf, Yb.
    handles: [rp::RigidBodyHandle; 6],
    /// Masses and inertias (principal, body axes) of the six bodies.
    mass: [f64; 6],
    inertia: [Vector3<f64>; 6],
    /// Per servo joint: parent, child, frame 1 (in the parent), frame 2 (in the child),
    /// its multibody link id.
    joints: [ServoJoint; 5],
    /// Unwrapped joint angles, rad, kept by continuity (rapier gives them mod 2π).
    angles: [f64; 5],
    /// Which body each robot collider belongs to.
    collider_body: Vec<(rp::ColliderHandle, usize)>,
    ground: Option<rp::ColliderHandle>,
    cfg: RapierRobotConfig,
    time: f64,
}

impl Clone for RapierRobot {
    fn clone(&self) -> Self {
        RapierRobot {
            bodies: self.bodies.clone(),
            colliders: self.colliders.clone(),
            impulse_joints: self.impulse_joints.clone(),
            multibody_joints: self.multibody_joints.clone(),
            islands: self.islands.clone(),
            broad_phase: self.broad_phase.clone(),
            narrow_phase: self.narrow_phase.clone(),
            ccd: self.ccd.clone(),
            // Scratch space and counters only: nothing carries over between steps.
            pipeline: rp::PhysicsPipeline::new(),
            params: self.params,
            gravity: self.gravity,
            handles: self.handles,
            mass: self.mass,
            inertia: self.inertia,
            joints: self.joints,
            angles: self.angles,
            collider_body: self.collider_body.clone(),
            ground: self.ground,
            cfg: self.cfg,
            time: self.time,
        }
    }
}

impl std::fmt::Debug for RapierRobot {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RapierRobot")
            .field("cfg", &self.cfg)
            .field("time", &self.time)
            .field("angles", &self.angles)
            .finish_non_exhaustive()
    }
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
        let mut ref_pose = [Isometry3::identity(); 6];
        for (i, b) in reference.bodies.iter().enumerate() {
            ref_pose[i] = Isometry3::from_parts(
                b.com.into(),
                UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(b.rot)),
            );
        }
        ref_pose[BACK_YOKE] = Isometry3::rotation(Vector3::z() * std::f64::consts::PI);

        let yoke_inertia = cfg.yoke_mass_kg * 1e-4; // a 1 cm radius of gyration
        let mut mass = [cfg.yoke_mass_kg; 6];
        let mut inertia = [Vector3::repeat(yoke_inertia); 6];
        mass[..4].copy_from_slice(&mp.mass);
        inertia[..4].copy_from_slice(&mp.inertia_body);

        let mut bodies = rp::RigidBodySet::new();
        let mut colliders = rp::ColliderSet::new();
        let front_pose = Isometry3::from_parts(
            (*front_position).into(),
            UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(
                *front_rotation,
            )),
        );
        let handles: [rp::RigidBodyHandle; 6] = std::array::from_fn(|i| {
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
        });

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
        for i in [2, 3] {
            for s in [-1.0, 1.0] {
                // Leg frames: z along −d, y the pivot axis, the two legs at ±(R − r) y.
                let pose = Isometry3::translation(0.0, s * side, 0.0) * y_to_z;
                let c = material(
                    rp::ColliderBuilder::cylinder(0.5 * mp.leg_length, mp.leg_radius)
                        .position(pose),
                );
                let h = colliders.insert_with_parent(c, handles[i], &mut bodies);
                collider_body.push((h, i));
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
            // Frame 1 in the parent, frame 2 in the child: the same world frame at q = 0.
            let joint_in_s = Isometry3::from_parts(pivot.into(), frame_with_x(&axis));
            let frame1 = ref_pose[parent].inverse() * joint_in_s;
            let frame2 = ref_pose[child].inverse() * joint_in_s;
            let mut data = rp::GenericJoint::new(rp::JointAxesMask::LOCKED_REVOLUTE_AXES);
            data.set_local_frame1(frame1)
                .set_local_frame2(frame2)
                .set_contacts_enabled(false);
            let range = model.joint_ranges()[j];
            if range[0].is_finite() && range[1].is_finite() {
                data.set_limits(rp::JointAxis::AngX, range);
            }
            multibody_joints
                .insert(handles[parent], handles[child], data, true)
                .ok_or_else(|| LandingError::Config("rapier refused a joint".into()))?;
            let link = multibody_joints
                .rigid_body_link(handles[child])
                .expect("inserted")
                .id;
            joints[j] = (parent, child, frame1, frame2, link);
        }
        let mut params = rp::IntegrationParameters {
            dt: cfg.dt_s,
            ..Default::default()
        };
        params.num_solver_iterations = cfg.solver_iterations;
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
            angles: [0.0; 5],
            collider_body,
            ground,
            cfg,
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

    fn multibody(&self) -> &rp::Multibody {
        let link = self.multibody_joints.rigid_body_link(self.handles[FRONT]);
        self.multibody_joints
            .get_multibody(link.expect("root").multibody)
            .expect("the robot's multibody")
    }

    fn multibody_mut(&mut self) -> &mut rp::Multibody {
        let link = *self
            .multibody_joints
            .rigid_body_link(self.handles[FRONT])
            .expect("root");
        self.multibody_joints
            .get_multibody_mut(link.multibody)
            .expect("the robot's multibody")
    }

    /// Degree-of-freedom index of servo joint `j` in the generalized velocity
    /// (the free root's 6 come first, then one per link in insertion order).
    fn dof(&self, j: usize) -> usize {
        5 + self.joints[j].4
    }

    /// Set the whole state: the front half's pose (its centre of mass, world),
    /// joint angles, the front half's velocity (of its centre of mass) and angular
    /// velocity (world), joint rates.
    pub fn set_state(
        &mut self,
        front_rotation: &Matrix3<f64>,
        front_position: &Vector3<f64>,
        q: &[f64; 5],
        front_velocity: &Vector3<f64>,
        front_angular_velocity: &Vector3<f64>,
        qd: &[f64; 5],
    ) {
        let pose = Isometry3::from_parts(
            (*front_position).into(),
            UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(
                *front_rotation,
            )),
        );
        self.bodies[self.handles[FRONT]].set_position(pose, true);
        // rapier keeps each joint's coordinate unwrapped, as we do in `angles`.
        let now = self.angles;
        let dofs: [usize; 5] = std::array::from_fn(|j| self.dof(j));
        let mb = self.multibody_mut();
        let mut disp = vec![0.0; mb.ndofs()];
        for j in 0..5 {
            disp[dofs[j]] = q[j] - now[j];
        }
        mb.apply_displacements(&disp);
        let mut v = mb.generalized_velocity_mut();
        for k in 0..3 {
            v[k] = front_velocity[k];
            v[3 + k] = front_angular_velocity[k];
        }
        for j in 0..5 {
            v[dofs[j]] = qd[j];
        }
        self.angles = *q;
        self.sync_bodies(true);
    }

    /// Forward kinematics from the generalized coordinates, written to the rigid
    /// bodies with their velocities (through the body Jacobians).
    /// `read_root_pose`: take the root's pose from F's rigid body (after
    /// [`RapierRobot::set_state`] moved it), else keep the multibody's.
    fn sync_bodies(&mut self, read_root_pose: bool) {
        let link = *self
            .multibody_joints
            .rigid_body_link(self.handles[FRONT])
            .expect("root");
        let mb = self
            .multibody_joints
            .get_multibody_mut(link.multibody)
            .expect("multibody");
        mb.forward_kinematics(&self.bodies, read_root_pose);
        mb.update_rigid_bodies(&mut self.bodies, true);
        let vels: Vec<(rp::RigidBodyHandle, Vector3<f64>, Vector3<f64>)> = mb
            .links()
            .map(|l| {
                let jv = mb.body_jacobian(l.link_id()) * mb.generalized_velocity();
                (
                    l.rigid_body_handle(),
                    Vector3::new(jv[0], jv[1], jv[2]),
                    Vector3::new(jv[3], jv[4], jv[5]),
                )
            })
            .collect();
        for (h, lin, ang) in vels {
            let rb = &mut self.bodies[h];
            rb.set_linvel(lin, false);
            rb.set_angvel(ang, false);
        }
    }

    /// Joint angles as rapier's joint rotations give them, in (−π, π].
    fn raw_angles(&self) -> [f64; 5] {
        let mb = self.multibody();
        std::array::from_fn(|j| {
            let (_, _, f1, f2, link) = self.joints[j];
            let rel = f1.inverse() * mb.link(link).expect("link").joint().body_to_parent() * f2;
            let m = rel.rotation.to_rotation_matrix();
            m[(2, 1)].atan2(m[(1, 1)])
        })
    }

    /// The multibody's damping per degree of freedom (zero: no external torque).
    pub fn damping(&self) -> DVector<f64> {
        self.multibody().damping().clone()
    }

    /// Time since this robot was built, s.
    pub fn time_s(&self) -> f64 {
        self.time
    }

    /// The build settings.
    pub fn config(&self) -> &RapierRobotConfig {
        &self.cfg
    }

    /// Gravity, world, m/s².
    pub fn set_gravity(&mut self, g: Vector3<f64>) {
        self.gravity = g;
    }

    /// Joint angles (unwrapped), rad, order of [`crate::flight::JOINT_NAMES`].
    pub fn joint_angles(&self) -> [f64; 5] {
        self.angles
    }

    /// Joint rates, rad/s.
    pub fn joint_rates(&self) -> [f64; 5] {
        let v = self.multibody().generalized_velocity();
        std::array::from_fn(|j| v[self.dof(j)])
    }

    /// World rotation of body `i` (0..4 as [`BODY_NAMES`], 4, 5 the yokes).
    pub fn body_rotation(&self, i: usize) -> Matrix3<f64> {
        self.bodies[self.handles[i]]
            .rotation()
            .to_rotation_matrix()
            .into_inner()
    }

    /// World position of body `i`'s centre of mass, m.
    pub fn body_position(&self, i: usize) -> Vector3<f64> {
        *self.bodies[self.handles[i]].translation()
    }

    /// The four bodies' (position, rotation), as [`crate::render`] draws them.
    pub fn body_poses(&self) -> crate::render::BodyPoses {
        std::array::from_fn(|i| (self.body_position(i), self.body_rotation(i)))
    }

    /// Velocity of body `i`'s centre of mass and its angular velocity, world.
    pub fn body_velocity(&self, i: usize) -> (Vector3<f64>, Vector3<f64>) {
        let rb = &self.bodies[self.handles[i]];
        (*rb.linvel(), *rb.angvel())
    }

    /// Mass of body `i`, kg.
    pub fn body_mass(&self, i: usize) -> f64 {
        self.mass[i]
    }

    /// Principal inertias of body `i` about its centre of mass, in its own
    /// axes ([`RapierRobot::body_rotation`]), kg m².
    pub fn body_inertia(&self, i: usize) -> Vector3<f64> {
        self.inertia[i]
    }

    /// Centre of mass of the robot (yokes included), world, m.
    pub fn com(&self) -> Vector3<f64> {
        let m: f64 = self.mass.iter().sum();
        (0..6)
            .map(|i| self.mass[i] * self.body_position(i))
            .sum::<Vector3<f64>>()
            / m
    }

    /// Linear momentum, world, kg m/s.
    pub fn linear_momentum(&self) -> Vector3<f64> {
        (0..6).map(|i| self.mass[i] * self.body_velocity(i).0).sum()
    }

    /// Angular momentum about the centre of mass, world, kg m²/s.
    pub fn angular_momentum(&self) -> Vector3<f64> {
        let c = self.com();
        let vc = self.linear_momentum() / self.mass.iter().sum::<f64>();
        (0..6)
            .map(|i| {
                let (v, w) = self.body_velocity(i);
                let r = self.body_rotation(i);
                let inertia_world = r * Matrix3::from_diagonal(&self.inertia[i]) * r.transpose();
                inertia_world * w + self.mass[i] * (self.body_position(i) - c).cross(&(v - vc))
            })
            .sum()
    }

    /// Kinetic energy, world frame (falling included), J.
    pub fn kinetic_energy(&self) -> f64 {
        (0..6)
            .map(|i| {
                let (v, w) = self.body_velocity(i);
                let w_body = self.body_rotation(i).transpose() * w;
                0.5 * self.mass[i] * v.norm_squared()
                    + 0.5 * w_body.dot(&self.inertia[i].component_mul(&w_body))
            })
            .sum()
    }

    /// Kinetic plus gravitational potential energy (zero at z = 0), J.
    pub fn mechanical_energy(&self) -> f64 {
        let m: f64 = self.mass.iter().sum();
        self.kinetic_energy() - m * self.gravity.dot(&self.com())
    }

    /// Kinetic energy in the centre-of-mass frame, J.
    pub fn internal_kinetic_energy(&self) -> f64 {
        let p = self.linear_momentum();
        self.kinetic_energy() - 0.5 * p.norm_squared() / self.mass.iter().sum::<f64>()
    }

    /// Landing tilts of F and B, degrees.
    pub fn tilts_deg(&self) -> [f64; 2] {
        [FRONT, BACK].map(|i| tilt_deg(&belly_normal(&self.body_rotation(i))))
    }

    /// Apply servo torques `tau` (joint side, N m) over the next step: on each
    /// joint an equal and opposite torque pair about its axis, so the robot as
    /// a whole feels none.
    pub fn set_joint_torques(&mut self, tau: &[f64; 5]) {
        for h in self.handles {
            self.bodies[h].reset_torques(false);
        }
        for (j, &t) in tau.iter().enumerate() {
            let (parent, child, f1, _, _) = self.joints[j];
            let axis = self.bodies[self.handles[parent]].rotation() * (f1.rotation * Vector3::x());
            self.bodies[self.handles[child]].add_torque(t * axis, false);
            self.bodies[self.handles[parent]].add_torque(-t * axis, false);
        }
    }

    /// The servo joints' block of the inverse generalized mass matrix,
    /// 1/(kg m²), from rapier's last factorisation (None before the first step):
    /// how each joint's rate answers a torque on any joint, the rest of the
    /// robot free.
    pub fn joint_inverse_inertia(&self) -> Option<Matrix5<f64>> {
        let mb = self.multibody();
        let lu = mb.inv_augmented_mass();
        let n = mb.ndofs();
        if lu.l().nrows() != n {
            return None;
        }
        let mut out = Matrix5::zeros();
        for j in 0..5 {
            let e = DVector::from_fn(n, |i, _| if i == self.dof(j) { 1.0 } else { 0.0 });
            let col = lu.solve(&e)?;
            for i in 0..5 {
                out[(i, j)] = col[self.dof(i)];
            }
        }
        Some(out)
    }

    /// Drive every joint with rapier's velocity motor toward `rates` (rad/s):
    /// no spring, an infinitely stiff damper, no torque bound. `None` switches
    /// the motors off.
    fn set_velocity_motors(&mut self, rates: Option<&[f64; 5]>) {
        let links: [usize; 5] = std::array::from_fn(|j| self.joints[j].4);
        let mb = self.multibody_mut();
        for j in 0..5 {
            let data = &mut mb.link_mut(links[j]).expect("link").joint.data;
            match rates {
                Some(r) => {
                    data.set_motor(rp::JointAxis::AngX, 0.0, r[j], 0.0, 1e12)
                        .set_motor_model(rp::JointAxis::AngX, rp::MotorModel::ForceBased)
                        .set_motor_max_force(rp::JointAxis::AngX, f64::MAX);
                }
                None => data.motor_axes = rp::JointAxesMask::empty(),
            }
        }
    }

    /// One rapier step.
    pub fn step(&mut self) {
        let before = self.raw_angles();
        self.pipeline.step(
            &self.gravity,
            &self.params,
            &mut self.islands,
            &mut self.broad_phase,
            &mut self.narrow_phase,
            &mut self.bodies,
            &mut self.colliders,
            &mut self.impulse_joints,
            &mut self.multibody_joints,
            &mut self.ccd,
            &(),
            &(),
        );
        self.sync_bodies(false);
        let after = self.raw_angles();
        for j in 0..5 {
            self.angles[j] += wrap_pi(after[j] - before[j]);
        }
        self.time += self.params.dt;
    }

    /// The ground contacts now: the total force on the robot (world, N) and which
    /// bodies touch.
    pub fn ground_contact(&self) -> (Vector3<f64>, [bool; 4]) {
        let mut force = Vector3::zeros();
        let mut touching = [false; 4];
        let Some(g) = self.ground else {
            return (force, touching);
        };
        for pair in self.narrow_phase.contact_pairs_with(g) {
            if !pair.has_any_active_contact {
                continue;
            }
            let (other, sign) = if pair.collider1 == g {
                (pair.collider2, -1.0)
            } else {
                (pair.collider1, 1.0)
            };
            // The impulse acts on collider 1 along −normal; flip it onto the robot.
            force -= sign * pair.total_impulse() / self.params.dt;
            if let Some(&(_, b)) = self.collider_body.iter().find(|(h, _)| *h == other) {
                touching[b] = true;
            }
        }
        (force, touching)
    }

    /// rapier's step, s.
    pub fn step_s(&self) -> f64 {
        self.params.dt
    }

    /// Total mass of the six bodies, kg.
    pub fn total_mass_kg(&self) -> f64 {
        self.mass.iter().sum()
    }

    /// Fly a prescribed shape trajectory with rapier's velocity motors: at each
    /// step the motors are told to reach `shape(t + dt)` (angles, rad) from where
    /// the joints are. Returns the flip angle (docs/model.md, degrees) after `duration`.
    /// `shape` also sees the robot before each step (to record it).
    pub fn fly_prescribed(
        &mut self,
        duration: f64,
        mut shape: impl FnMut(f64, &RapierRobot) -> [f64; 5],
    ) -> f64 {
        let n = (duration / self.params.dt).round() as usize;
        let mut flip = FlipTracker::new(&belly_normal(&self.body_rotation(FRONT)));
        for k in 0..n {
            let t_next = (k + 1) as f64 * self.params.dt;
            let target = shape(t_next, self);
            let q = self.angles;
            let rates: [f64; 5] = std::array::from_fn(|j| (target[j] - q[j]) / self.params.dt);
            self.set_velocity_motors(Some(&rates));
            self.step();
            flip.sample(&belly_normal(&self.body_rotation(FRONT)));
        }
        self.set_velocity_motors(None);
        flip.flip_deg()
    }
}

/// `table` flown by rapier3d without a ground, for `t_end` s: rapier's
/// multibody integrates the attitude while its velocity motors follow the
/// exact shape trajectory ([`RapierRobot::fly_prescribed`]). Returns rapier's
/// flip angle, degrees; `observe` sees the robot before each step.
pub fn rapier_flip(
    model: &RobotModel,
    release: &Release,
    table: &ServoTable,
    t_end: f64,
    cfg: RapierRobotConfig,
    mut observe: impl FnMut(&RapierRobot),
) -> Result<f64, LandingError> {
    let free_fall = FlightConfig {
        ground: false,
        ..FlightConfig::default()
    };
    let mut shape = Flight::new(model, release, free_fall).map_err(LandingError::Flight)?;
    let mut robot = RapierRobot::from_flight(&shape, cfg)?;
    let mut failed = None;
    let flip = robot.fly_prescribed(t_end, |t, r| {
        observe(r);
        if let Err(e) = drive_table(&mut shape, table, t) {
            failed.get_or_insert(e);
        }
        shape.joint_angles()
    });
    match failed {
        Some(e) => Err(LandingError::Flight(e)),
        None => Ok(flip),
    }
}
