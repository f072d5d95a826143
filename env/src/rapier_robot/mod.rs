//! # rapier_robot: the robot as a rapier3d multibody
//!
//! The exact solver of [`crate::flight`] owns the flight; contact is what
//! rapier3d is for. This module builds the robot of `docs/model.md` as a
//! rapier multibody (reduced coordinates: a free root and five revolute servo
//! joints), and reads and writes its state. [`crate::landing`] uses it to
//! simulate the impact and what follows.
//!
//! * Landing gear: with [`crate::gear`], each leg body is the legs and the
//!   crossbar, and each foot a body on a prismatic joint, limited to its
//!   travel ([`FOOT_NAMES`]).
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
//!
//! This module holds the robot's state, its servo control and its step;
//! `build` makes the bodies and joints, `state` reads them, and `prescribed`
//! flies a shape trajectory on rapier's motors.

use crate::dynamics::FRONT;
use nalgebra::{DMatrix, DVector, Isometry3, Matrix3, Rotation3, UnitQuaternion, Vector3};
use rapier3d_f64::prelude as rp;
use serde::{Deserialize, Serialize};

mod build;
mod prescribed;
mod state;

pub use prescribed::rapier_flip;

/// A waist yoke's isotropic inertia about the waist point, kg m²: a 1 cm
/// radius of gyration (the servo housing), in rapier and in the exported
/// descriptions alike.
pub fn yoke_inertia(yoke_mass_kg: f64) -> f64 {
    yoke_mass_kg * 1e-4
}

/// rapier body index of the front yoke Yf (after the four of [`BODY_NAMES`](crate::dynamics::BODY_NAMES)).
pub const FRONT_YOKE: usize = 4;
/// rapier body index of the back yoke Yb.
pub const BACK_YOKE: usize = 5;
/// rapier's step: its default 60 Hz frame.
pub const RAPIER_FRAME_S: f64 = 1.0 / 60.0;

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
    /// Natural frequency of rapier's contact regularisation, Hz (rapier's
    /// `contact_natural_frequency`).
    pub contact_hz: f64,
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
            contact_hz: 30.0,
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
    #[error(transparent)]
    Flight(crate::flight::FlightError),
}

/// A servo joint in rapier: parent and child body, frame 1 (in the parent),
/// frame 2 (in the child), and its multibody link id.
type ServoJoint = (usize, usize, Isometry3<f64>, Isometry3<f64>, usize);

/// Degree-of-freedom index of the one-degree-of-freedom joint of multibody
/// link `link` in the generalized velocity: the free root's 6 come first,
/// then one per link in insertion order.
fn link_dof(link: usize) -> usize {
    5 + link
}

/// The gear's feet, in the order of [`RapierRobot::foot_compression_m`].
pub const FOOT_NAMES: [&str; 4] = ["fore_left", "fore_right", "hind_left", "hind_right"];
/// rapier body indices of the feet, after the yokes.
pub const FOOT_BODIES: [usize; 4] = [6, 7, 8, 9];

/// A foot on its prismatic joint: the leg body that carries it, its own
/// body, frame 1 (in the leg), frame 2 (in the foot) with x the joint's
/// axis (toward the pivot: positive is compression), its multibody link id.
#[derive(Debug, Clone, Copy)]
struct FootJoint {
    leg: usize,
    body: usize,
    frame1: Isometry3<f64>,
    frame2: Isometry3<f64>,
    link: usize,
}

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
    /// F, B, Lf, Lb, Yf, Yb, then the gear's feet ([`FOOT_BODIES`]).
    handles: Vec<rp::RigidBodyHandle>,
    /// Masses and inertias (principal, body axes) of the bodies.
    mass: Vec<f64>,
    inertia: Vec<Vector3<f64>>,
    /// Per servo joint: parent, child, frame 1 (in the parent), frame 2 (in the child),
    /// its multibody link id.
    joints: [ServoJoint; 5],
    /// The gear's foot joints (none without a gear), order of [`FOOT_NAMES`].
    feet: Vec<FootJoint>,
    /// Unwrapped joint angles, rad, kept by continuity (rapier gives them mod 2π).
    angles: [f64; 5],
    /// Which body each robot collider belongs to.
    collider_body: Vec<(rp::ColliderHandle, usize)>,
    /// Each foot's collider, order of [`FOOT_NAMES`].
    foot_colliders: Vec<rp::ColliderHandle>,
    ground: Option<rp::ColliderHandle>,
    cfg: RapierRobotConfig,
    /// The robot it was built from (its landing gear among the rest).
    model: crate::model::RobotModel,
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
            handles: self.handles.clone(),
            mass: self.mass.clone(),
            inertia: self.inertia.clone(),
            joints: self.joints,
            feet: self.feet.clone(),
            angles: self.angles,
            collider_body: self.collider_body.clone(),
            foot_colliders: self.foot_colliders.clone(),
            ground: self.ground,
            cfg: self.cfg,
            model: self.model,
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

    /// Degree-of-freedom index of servo joint `j` in the generalized velocity.
    fn dof(&self, j: usize) -> usize {
        link_dof(self.joints[j].4)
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
        // The feet go back onto their stops, at rest on their legs.
        let feet: Vec<(usize, f64)> = self
            .feet
            .iter()
            .map(|f| link_dof(f.link))
            .zip(self.foot_compression_m())
            .collect();
        let mb = self.multibody_mut();
        let mut disp = vec![0.0; mb.ndofs()];
        for j in 0..5 {
            disp[dofs[j]] = q[j] - now[j];
        }
        for &(d, u) in &feet {
            disp[d] = -u;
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
        for &(d, _) in &feet {
            v[d] = 0.0;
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

    /// Apply servo torques `tau` (joint side, N m) over the next step: on each
    /// joint an equal and opposite torque pair about its axis, so the robot as
    /// a whole feels none.
    pub fn set_joint_torques(&mut self, tau: &[f64; 5]) {
        for &h in &self.handles {
            self.bodies[h].reset_torques(false);
        }
        for (j, &t) in tau.iter().enumerate() {
            let (parent, child, f1, _, _) = self.joints[j];
            let axis = self.bodies[self.handles[parent]].rotation() * (f1.rotation * Vector3::x());
            self.bodies[self.handles[child]].add_torque(t * axis, false);
            self.bodies[self.handles[parent]].add_torque(-t * axis, false);
        }
    }

    /// Apply the gear's generalized forces `force_n` (N, along each foot's
    /// axis: positive pushes the foot in) over the next step: an equal and
    /// opposite pair on the foot and on its leg, along one line through the
    /// foot's centre, so the robot as a whole feels none. Call after
    /// [`RapierRobot::set_joint_torques`].
    pub fn set_foot_forces(&mut self, force_n: &[f64]) {
        for &h in &self.handles {
            self.bodies[h].reset_forces(false);
        }
        for (f, &q) in self.feet.iter().zip(force_n) {
            let leg = &self.bodies[self.handles[f.leg]];
            let axis = leg.rotation() * (f.frame1.rotation * Vector3::x());
            let at = *self.bodies[self.handles[f.body]].translation();
            self.bodies[self.handles[f.body]].add_force(q * axis, false);
            self.bodies[self.handles[f.leg]].add_force_at_point(-q * axis, at.into(), false);
        }
    }

    /// Which feet the ground pushed in the last step (order of
    /// [`FOOT_NAMES`]): a contact with a positive impulse.
    pub fn feet_on_ground(&self) -> Vec<bool> {
        let Some(g) = self.ground else {
            return vec![false; self.feet.len()];
        };
        self.foot_colliders
            .iter()
            .map(|&c| {
                self.narrow_phase
                    .contact_pair(g, c)
                    .is_some_and(|p| p.has_any_active_contact && p.total_impulse().norm() > 0.0)
            })
            .collect()
    }

    /// How far each foot is pushed in from its stop, m (empty without a gear).
    pub fn foot_compression_m(&self) -> Vec<f64> {
        let mb = self.multibody();
        self.feet
            .iter()
            .map(|f| {
                let rel = f.frame1.inverse()
                    * mb.link(f.link).expect("link").joint().body_to_parent()
                    * f.frame2;
                rel.translation.vector.x
            })
            .collect()
    }

    /// How fast each foot is pushed in, m/s.
    pub fn foot_rates_m_s(&self) -> Vec<f64> {
        let v = self.multibody().generalized_velocity();
        self.feet.iter().map(|f| v[link_dof(f.link)]).collect()
    }

    /// The internal degrees of freedom's block of the inverse generalized
    /// mass matrix (the five servo joints, then the feet), from rapier's last
    /// factorisation (None before the first step): how each joint's rate
    /// answers a generalized force on any joint, the rest of the robot free.
    ///
    /// `pinned`: feet (order of [`FOOT_NAMES`]) whose ground contact holds
    /// them; each one's vertical velocity is held fixed in the answer (the
    /// Schur complement of its contact row), as the contact solver will.
    pub fn internal_inverse_inertia(&self, pinned: &[bool]) -> Option<DMatrix<f64>> {
        let mb = self.multibody();
        let lu = mb.inv_augmented_mass();
        let n = mb.ndofs();
        if lu.l().nrows() != n {
            return None;
        }
        let dofs: Vec<usize> = (0..5)
            .map(|j| self.dof(j))
            .chain(self.feet.iter().map(|f| link_dof(f.link)))
            .collect();
        let k = dofs.len();
        // M⁻¹ S: the answer of every degree of freedom to each internal one.
        let mut m_inv_s = DMatrix::zeros(n, k);
        for (c, &dj) in dofs.iter().enumerate() {
            let e = DVector::from_fn(n, |i, _| if i == dj { 1.0 } else { 0.0 });
            m_inv_s.set_column(c, &lu.solve(&e)?);
        }
        let mut out = DMatrix::from_fn(k, k, |r, c| m_inv_s[(dofs[r], c)]);
        // Each pinned foot's vertical velocity row J (world z of its centre).
        let rows: Vec<DVector<f64>> = self
            .feet
            .iter()
            .zip(pinned)
            .filter(|(_, &p)| p)
            .map(|(f, _)| mb.body_jacobian(f.link).row(2).transpose())
            .collect();
        if !rows.is_empty() {
            let j = DMatrix::from_fn(rows.len(), n, |r, c| rows[r][c]);
            let m_inv_jt = {
                let mut out = DMatrix::zeros(n, rows.len());
                for (c, row) in rows.iter().enumerate() {
                    out.set_column(c, &lu.solve(row)?);
                }
                out
            };
            let a = &j * &m_inv_jt;
            let a_inv = a.try_inverse()?;
            // S' M⁻¹ Jᵀ (J M⁻¹ Jᵀ)⁻¹ J M⁻¹ S.
            let left = DMatrix::from_fn(k, rows.len(), |r, c| m_inv_jt[(dofs[r], c)]);
            out -= left * a_inv * (&j * &m_inv_s);
        }
        Some(out)
    }

    /// The landing gear, when the robot has one.
    pub fn gear(&self) -> Option<&crate::gear::LandingGear> {
        self.model.gear.as_ref()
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

    /// Total mass of the bodies, kg.
    pub fn total_mass_kg(&self) -> f64 {
        self.mass.iter().sum()
    }
}
