//! What the rapier robot's state reads: joint angles and rates, the bodies'
//! poses and velocities, mass properties, momentum, energies and the landing
//! tilts. World frame unless a name says otherwise.

use super::{RapierRobot, RapierRobotConfig};
use crate::dynamics::{BACK, FRONT};
use crate::metrics::{belly_normal, tilt_deg};
use nalgebra::{DVector, Matrix3, Vector3};

impl RapierRobot {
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

    /// World rotation of body `i` (0..4 as [`BODY_NAMES`](crate::dynamics::BODY_NAMES), 4, 5 the yokes).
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

    /// The four bodies' (position, rotation), as [`crate::render`] draws them:
    /// with a gear, a leg pair's position is where the flight puts its
    /// centre of mass, with the feet on their stops.
    pub fn body_poses(&self) -> crate::render::BodyPoses {
        // How much further from the pivot the flight's leg pair (feet
        // included) has its centre of mass than the rapier leg body, m.
        let shift = self.gear().map_or(0.0, |g| {
            crate::gear::leg_mass(&self.model).com_from_pivot_m
                - crate::gear::legs_and_crossbar(&self.model, g).com_from_pivot_m
        });
        std::array::from_fn(|i| {
            let (p, r) = (self.body_position(i), self.body_rotation(i));
            match i {
                2 | 3 => (p - shift * r.column(2), r),
                _ => (p, r),
            }
        })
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
        (0..self.handles.len())
            .map(|i| self.mass[i] * self.body_position(i))
            .sum::<Vector3<f64>>()
            / m
    }

    /// Linear momentum, world, kg m/s.
    pub fn linear_momentum(&self) -> Vector3<f64> {
        (0..self.handles.len())
            .map(|i| self.mass[i] * self.body_velocity(i).0)
            .sum()
    }

    /// Angular momentum about the centre of mass, world, kg m²/s.
    pub fn angular_momentum(&self) -> Vector3<f64> {
        let c = self.com();
        let vc = self.linear_momentum() / self.mass.iter().sum::<f64>();
        (0..self.handles.len())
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
        (0..self.handles.len())
            .map(|i| {
                let (v, w) = self.body_velocity(i);
                let w_body = self.body_rotation(i).transpose() * w;
                0.5 * self.mass[i] * v.norm_squared()
                    + 0.5 * w_body.dot(&self.inertia[i].component_mul(&w_body))
            })
            .sum()
    }

    /// Kinetic plus gravitational potential energy (zero at z = 0), plus
    /// the gear's springs' energy above their stops, J.
    pub fn mechanical_energy(&self) -> f64 {
        let m: f64 = self.mass.iter().sum();
        self.kinetic_energy() - m * self.gravity.dot(&self.com()) + self.spring_energy_j()
    }

    /// The gear's springs' energy above their stops, J (0 without a gear).
    pub fn spring_energy_j(&self) -> f64 {
        match self.gear() {
            None => 0.0,
            Some(g) => self
                .foot_compression_m()
                .iter()
                .map(|&u| g.spring_energy_j(u))
                .sum(),
        }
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
}
