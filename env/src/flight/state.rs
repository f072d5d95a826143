//! What the flight's state reads, at the committed time: the bodies' poses
//! and velocities, the front half's gyro and gravity direction, the angular
//! momentum, the kinetic energy and servo work, the flip angle and landing
//! tilts, and the summary of docs/model.md. World frame unless a name says
//! otherwise.

use super::{Energy, Flight, FlightSummary, TouchDown};
use crate::dynamics::{BACK, FRONT};
use crate::metrics::{belly_normal, landing_ready, quat_wxyz, tilt_deg};
use nalgebra::{Matrix3, UnitQuaternion, Vector3};

impl Flight {
    /// Time since release, s.
    pub fn time_s(&self) -> f64 {
        self.time
    }

    /// Joint angles (q2, q3, q5, q7, q9), rad.
    pub fn joint_angles(&self) -> [f64; 5] {
        std::array::from_fn(|j| self.joints[j].angle)
    }

    /// Joint rates, joint side, rad/s.
    pub fn joint_rates(&self) -> [f64; 5] {
        std::array::from_fn(|j| self.joints[j].rate)
    }

    /// Attitude of S: rotation taking S axes into world axes.
    pub fn attitude(&self) -> UnitQuaternion<f64> {
        UnitQuaternion::new_unchecked(self.attitude)
    }

    /// Rotation taking body `i`'s axes (see [`BODY_NAMES`](crate::dynamics::BODY_NAMES)) into world axes.
    pub fn body_rotation(&self, i: usize) -> Matrix3<f64> {
        self.attitude().to_rotation_matrix().into_inner() * self.shape.bodies[i].rot
    }

    /// World position of body `i`'s centre of mass, m.
    pub fn body_position(&self, i: usize) -> Vector3<f64> {
        let rot = self.attitude().to_rotation_matrix().into_inner();
        self.com_position_at(self.time) + rot * (self.shape.bodies[i].com - self.shape.com)
    }

    /// Every body's (position, rotation), as [`crate::render`] draws them.
    pub fn body_poses(&self) -> crate::render::BodyPoses {
        std::array::from_fn(|i| (self.body_position(i), self.body_rotation(i)))
    }

    /// World position of the waist point O, m.
    pub fn waist_position(&self) -> Vector3<f64> {
        let rot = self.attitude().to_rotation_matrix().into_inner();
        self.com_position_at(self.time) - rot * self.shape.com
    }

    /// Angular velocity of S, world frame, rad/s.
    pub fn base_angular_velocity_world(&self) -> Vector3<f64> {
        self.attitude() * self.omega(&self.attitude, &self.shape)
    }

    /// Angular velocity of body `i`, world frame, rad/s.
    pub fn body_angular_velocity_world(&self, i: usize) -> Vector3<f64> {
        let w = self.omega(&self.attitude, &self.shape);
        self.attitude() * self.shape.body_angular_velocity(i, &w)
    }

    /// Velocity of body `i`'s centre of mass, world frame, m/s.
    pub fn body_velocity_world(&self, i: usize) -> Vector3<f64> {
        let w = self.omega(&self.attitude, &self.shape);
        self.com_velocity_at(self.time) + self.attitude() * self.shape.body_velocity(i, &w)
    }

    /// What a gyroscope on the front half reads: its angular velocity in its own axes, rad/s.
    pub fn front_gyro(&self) -> Vector3<f64> {
        let w = self.omega(&self.attitude, &self.shape);
        self.shape.bodies[FRONT].rot.transpose() * self.shape.body_angular_velocity(FRONT, &w)
    }

    /// The gravity direction (unit) in the front half's axes: an attitude estimate.
    pub fn front_gravity_direction(&self) -> Vector3<f64> {
        self.body_rotation(FRONT).transpose() * Vector3::new(0.0, 0.0, -1.0)
    }

    /// Total angular momentum about the centre of mass, world, kg m²/s, from
    /// the bodies' velocities.
    pub fn angular_momentum_world(&self) -> Vector3<f64> {
        let w = self.omega(&self.attitude, &self.shape);
        self.attitude() * self.shape.angular_momentum(&self.mp, &w)
    }

    /// The conserved angular momentum the flight was released with, world.
    pub fn initial_angular_momentum(&self) -> Vector3<f64> {
        self.angular_momentum
    }

    /// Kinetic energy in the centre-of-mass frame, J.
    pub fn kinetic_energy(&self) -> f64 {
        let w = self.omega(&self.attitude, &self.shape);
        self.shape.kinetic_energy(&self.mp, &w)
    }

    /// Kinetic energy in the centre-of-mass frame at release, J.
    pub fn initial_kinetic_energy(&self) -> f64 {
        self.kinetic_energy0
    }

    /// Servo torques now (order q2, q3, q5, q7, q9), N m.
    pub fn servo_torques(&self) -> [f64; 5] {
        let w = self.omega(&self.attitude, &self.shape);
        self.shape.inverse_dynamics(&self.mp, &w).torque
    }

    /// Height of the lowest point of the robot above the ground, m.
    pub fn clearance_m(&self) -> f64 {
        self.lowest_point(&self.attitude, &self.shape, self.time).0
    }

    /// The touch-down, once it has happened.
    pub fn touchdown(&self) -> Option<TouchDown> {
        self.touchdown
    }

    /// Servo work so far.
    pub fn energy(&self) -> Energy {
        self.energy
    }

    /// Flip angle so far, degrees (docs/model.md).
    pub fn flip_deg(&self) -> f64 {
        self.flip.flip_deg()
    }

    /// Signed flip φ(t) − φ(0), rad.
    pub fn signed_flip_rad(&self) -> f64 {
        self.flip.signed_flip_rad()
    }

    /// Landing tilt of the front (F) and back (B) halves now, degrees.
    pub fn tilts_deg(&self) -> [f64; 2] {
        [
            tilt_deg(&belly_normal(&self.body_rotation(FRONT))),
            tilt_deg(&belly_normal(&self.body_rotation(BACK))),
        ]
    }

    /// The figures of docs/model.md now.
    pub fn summary(&self) -> FlightSummary {
        let [tf, tb] = self.tilts_deg();
        let joints = self.joint_angles();
        FlightSummary {
            flip_deg: self.flip_deg(),
            tilt_front_deg: tf,
            tilt_back_deg: tb,
            energy: self.energy,
            max_angular_momentum: self.max_l,
            t_end_s: self.time,
            joints_rad: joints,
            joint_rates_rad_s: self.joint_rates(),
            internal_kinetic_energy_j: self.kinetic_energy(),
            front_quat_wxyz: quat_wxyz(&self.body_rotation(FRONT)),
            touchdown: self.touchdown,
            landing_ready: landing_ready(&joints),
        }
    }
}
