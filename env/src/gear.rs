//! The landing gear: a sprung, damped foot at the end of each leg, carried
//! out to the side on a crossbar.
//!
//! Each leg pair ends in a crossbar across the pair (along the leg body's y,
//! the swing axis) at the legs' tips. Each end of the bar carries a strut,
//! parallel to the legs, on which a ball foot slides: a prismatic joint along
//! the leg direction d with a spring (rate k, preload P) and a damper (c)
//! that push the foot out against its stop. So the four feet stand at
//! ±`foot_offset_m` from the spine, `travel_m` beyond the legs' tips, and a
//! foot pushed in by u ∈ [0, travel] feels F = P + k u + c u̇ outward.
//!
//! Frames: the leg body's frame of `docs/model.md` (z along −d, y the swing
//! axis through the pivot). Units are SI.
//!
//! * In flight the feet rest on their stops (the preload holds them), so each
//!   leg pair with its crossbar and feet is one rigid body: [`LegMass`] gives
//!   its exact mass, centre of mass and inertia, and the flight uses them.
//! * After touch-down each foot is a rapier body on its own prismatic joint
//!   (`crate::rapier_robot`), and the spring and damper act on it as stably
//!   as the servos' PD (`crate::landing`).

use crate::model::{readable, within, ModelError, RobotModel};
use serde::{Deserialize, Serialize};

/// The landing gear's design. [`LandingGear::default_design`] is the one
/// `docs/model.md` gives, with its reasons.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LandingGear {
    /// Lateral distance of each foot's centre from the spine, m (the
    /// footprint is twice it).
    pub foot_offset_m: f64,
    /// How far each foot can be pushed in along its strut, m.
    pub travel_m: f64,
    /// Spring rate of each foot, N/m.
    pub spring_n_per_m: f64,
    /// Spring force on each foot at its stop (u = 0), N.
    pub preload_n: f64,
    /// Damping of each foot, N s/m.
    pub damping_ns_per_m: f64,
    /// Mass of each foot (ball, slider and its half of the spring), kg.
    pub foot_mass_kg: f64,
    /// Radius of each ball foot, m.
    pub foot_radius_m: f64,
    /// Mass of each crossbar with its two struts (one per leg pair), kg.
    pub crossbar_mass_kg: f64,
}

impl LandingGear {
    /// The default gear of `docs/model.md`.
    pub fn default_design() -> Self {
        LandingGear {
            foot_offset_m: 0.08,
            travel_m: 0.05,
            spring_n_per_m: 3000.0,
            preload_n: 20.0,
            damping_ns_per_m: 300.0,
            foot_mass_kg: 0.02,
            foot_radius_m: 0.01,
            crossbar_mass_kg: 0.03,
        }
    }

    /// Refuse a gear that no robot could carry, naming the field (`gear.…`).
    pub fn validate(&self, model: &RobotModel) -> Result<(), ModelError> {
        let leg_r = model.legs.radius_m;
        within("gear.foot_radius_m", self.foot_radius_m, [1e-3, 0.1], "m")?;
        within("gear.travel_m", self.travel_m, [1e-3, 0.3], "m")?;
        within(
            "gear.spring_n_per_m",
            self.spring_n_per_m,
            [1.0, 1e7],
            "N/m",
        )?;
        within("gear.preload_n", self.preload_n, [0.0, 1e4], "N")?;
        within(
            "gear.damping_ns_per_m",
            self.damping_ns_per_m,
            [0.0, 1e5],
            "N s/m",
        )?;
        within("gear.foot_mass_kg", self.foot_mass_kg, [1e-4, 10.0], "kg")?;
        within(
            "gear.crossbar_mass_kg",
            self.crossbar_mass_kg,
            [0.0, 10.0],
            "kg",
        )?;
        within("gear.foot_offset_m", self.foot_offset_m, [0.0, 1.0], "m")?;
        // The two feet of a pair must not overlap: each stays on its own side.
        if self.foot_offset_m <= self.foot_radius_m {
            return Err(ModelError::Gear(format!(
                "gear.foot_offset_m = {} m puts each foot inside the other: it must exceed gear.foot_radius_m = {} m",
                readable(self.foot_offset_m),
                readable(self.foot_radius_m)
            )));
        }
        if self.foot_offset_m < model.torso.radius_m - leg_r {
            return Err(ModelError::Gear(format!(
                "gear.foot_offset_m = {} m puts the feet inside the legs, which stand at ±{} m: it must be at least that",
                readable(self.foot_offset_m),
                readable(model.torso.radius_m - leg_r)
            )));
        }
        let carried = 2.0 * self.foot_mass_kg + self.crossbar_mass_kg;
        if carried > model.legs.mass_kg {
            return Err(ModelError::Gear(format!(
                "gear.foot_mass_kg and gear.crossbar_mass_kg make {} kg per leg pair, heavier than the legs that carry it (legs.mass_kg = {} kg)",
                readable(carried),
                readable(model.legs.mass_kg)
            )));
        }
        // The spring's precompression P/k must fit a spring a robot carries:
        // no longer than its travel four times over.
        let precompression = self.preload_n / self.spring_n_per_m;
        if precompression > 4.0 * self.travel_m {
            return Err(ModelError::Gear(format!(
                "gear.spring_n_per_m = {} N/m cannot hold gear.preload_n = {} N: it would be compressed {} m, more than 4 × gear.travel_m",
                readable(self.spring_n_per_m),
                readable(self.preload_n),
                readable(precompression)
            )));
        }
        Ok(())
    }

    /// Distance of the feet's centres from the pivot along d, m, at rest on
    /// their stops: the legs' length and the travel.
    pub fn foot_reach_m(&self, leg_length_m: f64) -> f64 {
        leg_length_m + self.travel_m
    }

    /// The spring's stored energy at compression `u` (m), J, above its
    /// energy at the stop.
    pub fn spring_energy_j(&self, u: f64) -> f64 {
        self.preload_n * u + 0.5 * self.spring_n_per_m * u * u
    }
}

/// A leg pair's mass properties, in the leg body's frame (z along −d, y the
/// swing axis, origin at the pivot).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegMass {
    /// Mass, kg.
    pub mass_kg: f64,
    /// Distance of the centre of mass from the pivot along d, m.
    pub com_from_pivot_m: f64,
    /// Principal inertias about the centre of mass, leg body axes (x, y, z), kg m².
    pub inertia: [f64; 3],
}

/// The two legs of a pair as `docs/model.md` gives them: two solid cylinders
/// of m/2 at ±(R − r) along y, each from the pivot to h along d.
fn bare_legs(model: &RobotModel) -> LegMass {
    let (m_l, r, h) = (model.legs.mass_kg, model.legs.radius_m, model.legs.length_m);
    let off2 = (model.torso.radius_m - r) * (model.torso.radius_m - r);
    let trans = m_l * (3.0 * r * r + h * h) / 12.0;
    LegMass {
        mass_kg: m_l,
        com_from_pivot_m: 0.5 * h,
        inertia: [trans + m_l * off2, trans, 0.5 * m_l * r * r + m_l * off2],
    }
}

/// Parts of a leg pair: (mass, distance along d, lateral offset, own
/// inertia about its centre in leg axes). Each part is symmetric about the
/// leg body's x-z plane.
type Part = (f64, f64, f64, [f64; 3]);

/// Sum parts about their joint centre of mass (parallel axes).
fn combine(parts: &[Part]) -> LegMass {
    let mass: f64 = parts.iter().map(|p| p.0).sum();
    let z = parts.iter().map(|p| p.0 * p.1).sum::<f64>() / mass;
    let mut inertia = [0.0; 3];
    for &(m, s, y, own) in parts {
        let dz2 = (s - z) * (s - z);
        inertia[0] += own[0] + m * (y * y + dz2);
        inertia[1] += own[1] + m * dz2;
        inertia[2] += own[2] + m * y * y;
    }
    LegMass {
        mass_kg: mass,
        com_from_pivot_m: z,
        inertia,
    }
}

/// The legs with the crossbar and its struts (the rapier leg body: the
/// feet are bodies of their own there).
pub fn legs_and_crossbar(model: &RobotModel, gear: &LandingGear) -> LegMass {
    let legs = bare_legs(model);
    let h = model.legs.length_m;
    // The crossbar: a thin rod of length 2w across the tips, along y.
    let w = gear.foot_offset_m;
    let bar = gear.crossbar_mass_kg * (2.0 * w) * (2.0 * w) / 12.0;
    combine(&[
        (legs.mass_kg, legs.com_from_pivot_m, 0.0, legs.inertia),
        (gear.crossbar_mass_kg, h, 0.0, [bar, 0.0, bar]),
    ])
}

/// A ball foot's own inertia about its centre, kg m².
pub fn foot_inertia(gear: &LandingGear) -> f64 {
    0.4 * gear.foot_mass_kg * gear.foot_radius_m * gear.foot_radius_m
}

/// A leg pair as the flight carries it: the bare legs without a gear, else
/// legs, crossbar and both feet on their stops as one rigid body.
pub fn leg_mass(model: &RobotModel) -> LegMass {
    let Some(gear) = &model.gear else {
        return bare_legs(model);
    };
    let carrier = legs_and_crossbar(model, gear);
    let reach = gear.foot_reach_m(model.legs.length_m);
    let i_f = foot_inertia(gear);
    let foot = |side: f64| -> Part {
        (
            gear.foot_mass_kg,
            reach,
            side * gear.foot_offset_m,
            [i_f; 3],
        )
    };
    combine(&[
        (
            carrier.mass_kg,
            carrier.com_from_pivot_m,
            0.0,
            carrier.inertia,
        ),
        foot(-1.0),
        foot(1.0),
    ])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn geared() -> RobotModel {
        RobotModel {
            gear: Some(LandingGear::default_design()),
            ..RobotModel::paper()
        }
    }

    #[test]
    fn no_gear_gives_the_contracts_legs() {
        let m = RobotModel::paper();
        let l = leg_mass(&m);
        assert_eq!(l.mass_kg, 0.5);
        assert_eq!(l.com_from_pivot_m, 0.05);
    }

    #[test]
    fn the_geared_legs_sum_their_parts() {
        let m = geared();
        let g = m.gear.unwrap();
        let l = leg_mass(&m);
        let total = 0.5 + g.crossbar_mass_kg + 2.0 * g.foot_mass_kg;
        assert!((l.mass_kg - total).abs() < 1e-15);
        // The crossbar at the tips (0.1 m), the feet `travel_m` beyond them.
        let feet = 0.1 + g.travel_m;
        let first_moment = 0.5 * 0.05 + g.crossbar_mass_kg * 0.1 + 2.0 * g.foot_mass_kg * feet;
        assert!((l.com_from_pivot_m - first_moment / total).abs() < 1e-15);
        // About the swing axis through the pivot, by points and cylinders
        // summed directly: I_pivot = I_com + M z².
        let h: f64 = 0.1;
        let r: f64 = 0.015;
        let legs_pivot = 0.5 * (3.0 * r * r + h * h) / 12.0 + 0.5 * 0.05 * 0.05;
        let bar_pivot = g.crossbar_mass_kg * h * h;
        let feet_pivot = 2.0 * (foot_inertia(&g) + g.foot_mass_kg * feet * feet);
        let direct = legs_pivot + bar_pivot + feet_pivot;
        let ours = l.inertia[1] + total * l.com_from_pivot_m * l.com_from_pivot_m;
        assert!((direct - ours).abs() < 1e-15, "{direct} vs {ours}");
    }

    #[test]
    fn bad_gears_are_refused_by_field() {
        type Edit = fn(&mut LandingGear);
        let cases: [(Edit, &str); 7] = [
            (|g| g.travel_m = 0.0, "gear.travel_m"),
            (|g| g.travel_m = f64::NAN, "gear.travel_m"),
            (|g| g.spring_n_per_m = 10.0, "cannot hold gear.preload_n"),
            (|g| g.foot_mass_kg = 0.3, "heavier than the legs"),
            (|g| g.foot_offset_m = 0.005, "inside the other"),
            (|g| g.foot_offset_m = 0.015, "inside the legs"),
            (|g| g.damping_ns_per_m = -1.0, "gear.damping_ns_per_m"),
        ];
        for (edit, want) in cases {
            let mut m = geared();
            edit(m.gear.as_mut().unwrap());
            let err = m.validate().unwrap_err().to_string();
            assert!(err.contains(want), "{want}: {err}");
        }
        geared().validate().unwrap();
    }

    #[test]
    fn the_gear_round_trips_through_toml() {
        let m = geared();
        let text = m.to_toml_string();
        assert!(text.contains("[gear]"), "{text}");
        assert_eq!(RobotModel::from_toml_str(&text).unwrap(), m);
        let bad = text.replace("[gear]", "[gear]\nstroke = 1");
        let err = RobotModel::from_toml_str(&bad).unwrap_err().to_string();
        assert!(err.contains("stroke"), "{err}");
    }
}
