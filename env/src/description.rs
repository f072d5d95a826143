//! The robot as a description other engines load: MJCF (MuJoCo) and URDF
//! (PyBullet, ROS).
//!
//! The kinematic tree is rooted at the front torso half F (a free joint),
//! with every frame, axis and sign of `docs/model.md`:
//! F → fore legs Lf (q2); F → front yoke Yf (q5) → back yoke Yb (q7) →
//! back torso B (q9) → hind legs Lb (q3). Each body's frame is the
//! contract's body frame, its origin at the contract's point (O for the
//! torso halves and yokes, the shoulder and hip for the legs), and each
//! body carries its exact mass, centre of mass and inertia as an
//! `<inertial>`, so the engine computes nothing from the geoms.
//!
//! With a landing gear (`crate::gear`), each leg body carries its crossbar
//! and two foot bodies, each on a slide joint along the leg with the gear's
//! travel as its range, its spring (`stiffness`, with `springref` = −P/k so
//! that the foot at its stop feels the preload P) and its damper. The stops
//! are stiff (`solreflimit` 1 ms, `solimplimit` 0.99), so the preload holds
//! each foot on its stop in flight to about 10 µm, as the flight assumes.
//!
//! URDF has the same tree, links for bodies and joints between them. It has
//! no springs, no actuators and no ground: the servos' limits are the
//! joints' `effort` and `velocity`. So it refuses a gear, whose springs it
//! would drop.
//!
//! Written by hand, as text: each format is a few dozen elements, and no
//! well-kept Rust crate writes MJCF or URDF.

use crate::landing::LandingConfig;
use crate::model::{ModelError, RobotModel};
use crate::rapier_robot::yoke_inertia;
use std::fmt::Write as _;

/// What the description holds beyond the robot itself.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DescriptionConfig {
    /// The landing's settings the descriptions carry: each yoke's mass at O
    /// (the servo housings, 52 g; the flight's yokes are massless, and the
    /// contract allows 1e-7 kg for an engine that needs mass), the servos'
    /// stall torque at the servo shaft and their PD gains at the joint, and
    /// the ground's friction. Checked by [`LandingConfig::validate`].
    pub landing: LandingConfig,
    /// Where the robot's front half starts, m above the ground.
    pub height_m: f64,
}

impl Default for DescriptionConfig {
    fn default() -> Self {
        DescriptionConfig {
            landing: LandingConfig::default(),
            height_m: 2.0,
        }
    }
}

/// Why a description was refused.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum DescriptionError {
    #[error(transparent)]
    Model(#[from] ModelError),
    #[error(transparent)]
    Settings(#[from] crate::landing::LandingError),
    #[error("height_m = {0} must be in (0, 100] m")]
    Height(f64),
    /// URDF has no joint springs, so it cannot carry the gear's.
    #[error("the model has a landing gear ([gear]), whose springs (gear.spring_n_per_m, gear.preload_n) URDF cannot carry: export it as MJCF, or the robot without a gear as URDF")]
    Gear,
}

/// Numbers in full precision (shortest round trip), so the engine reads the
/// model's own values.
fn n(x: f64) -> String {
    format!("{x:?}")
}

/// Refuse a model or a setting the formats cannot carry, by name; else the
/// model's mass properties.
fn checked(
    model: &RobotModel,
    cfg: &DescriptionConfig,
) -> Result<crate::dynamics::MassProperties, DescriptionError> {
    model.validate()?;
    cfg.landing.validate()?;
    if !(cfg.height_m > 0.0 && cfg.height_m <= 100.0) {
        return Err(DescriptionError::Height(cfg.height_m));
    }
    Ok(crate::dynamics::MassProperties::new(model))
}

/// `model` as MJCF, with `provenance` (which code and model wrote it) in a
/// comment at the top. Refused by name: a model outside its bounds, and a
/// yoke mass or servo setting the formats cannot carry.
pub fn mjcf(
    model: &RobotModel,
    cfg: &DescriptionConfig,
    provenance: &str,
) -> Result<String, DescriptionError> {
    let mp = checked(model, cfg)?;
    let (hh, rr) = (mp.torso_length, mp.torso_radius);
    let (r, h) = (mp.leg_radius, mp.leg_length);
    let m_t = model.torso.mass_kg;
    let ti = mp.inertia_body[0];
    let legs_range = model.limits.leg_swing_rad;
    let bend_range = model.limits.waist_bend_rad;
    let gear = model.servos.leg_gear_ratio;
    let (y, yi) = (
        cfg.landing.yoke_mass_kg,
        yoke_inertia(cfg.landing.yoke_mass_kg),
    );
    let torso = |name: &str| {
        format!(
            r#"<inertial pos="{} 0 0" mass="{}" diaginertia="{} {} {}"/>
<geom name="{name}" type="cylinder" fromto="0 0 0 {} 0 0" size="{}" class="body"/>"#,
            n(hh / 2.0),
            n(m_t),
            n(ti.x),
            n(ti.y),
            n(ti.z),
            n(hh),
            n(rr)
        )
    };
    // The leg pair: its frame at the pivot, the legs along −z at ±(R − r) y.
    // With a gear, the body is the legs and the crossbar, and the feet are
    // bodies of their own on their slide joints.
    let carrier = match &model.gear {
        Some(g) => crate::gear::legs_and_crossbar(model, g),
        None => crate::gear::leg_mass(model),
    };
    let legs = |name: &str, joint: &str| {
        let off = rr - r;
        let mut body = format!(
            r#"<body name="{name}" pos="{} 0 {}">
<joint name="{joint}" type="hinge" axis="0 -1 0" range="{} {}"/>
<inertial pos="0 0 {}" mass="{}" diaginertia="{} {} {}"/>
<geom name="{name}_left" type="cylinder" fromto="0 {} 0 0 {} {}" size="{}" class="body"/>
<geom name="{name}_right" type="cylinder" fromto="0 {} 0 0 {} {}" size="{}" class="body"/>"#,
            n(hh - r),
            n(-(rr + r)),
            n(legs_range[0]),
            n(legs_range[1]),
            n(-carrier.com_from_pivot_m),
            n(carrier.mass_kg),
            n(carrier.inertia[0]),
            n(carrier.inertia[1]),
            n(carrier.inertia[2]),
            n(off),
            n(off),
            n(-h),
            n(r),
            n(-off),
            n(-off),
            n(-h),
            n(r),
        );
        if let Some(g) = &model.gear {
            let w = g.foot_offset_m;
            let i_f = crate::gear::foot_inertia(g);
            let _ = write!(
                body,
                r#"
<geom name="{name}_crossbar" type="capsule" fromto="0 {} {} 0 {} {}" size="{}" class="body"/>"#,
                n(-w),
                n(-h),
                n(w),
                n(-h),
                n(crate::flight::CROSSBAR_RADIUS_M)
            );
            for side in ["left", "right"] {
                let y = if side == "left" { w } else { -w };
                // Positive slide pushes the foot in, toward the pivot (+z).
                let _ = write!(
                    body,
                    r#"
<body name="{name}_{side}_foot" pos="0 {} {}">
<joint name="{name}_{side}_foot" type="slide" axis="0 0 1" range="0 {}" stiffness="{}" springref="{}" damping="{}" solreflimit="0.001 1" solimplimit="0.99 0.99 0.001"/>
<inertial pos="0 0 0" mass="{}" diaginertia="{} {} {}"/>
<geom name="{name}_{side}_foot" type="sphere" size="{}" class="body"/>
</body>"#,
                    n(y),
                    n(-g.foot_reach_m(h)),
                    n(g.travel_m),
                    n(g.spring_n_per_m),
                    n(-g.preload_n / g.spring_n_per_m),
                    n(g.damping_ns_per_m),
                    n(g.foot_mass_kg),
                    n(i_f),
                    n(i_f),
                    n(i_f),
                    n(g.foot_radius_m),
                );
            }
        }
        body.push_str("\n</body>");
        body
    };
    let yoke = format!(
        r#"<inertial pos="0 0 0" mass="{}" diaginertia="{} {} {}"/>"#,
        n(y),
        n(yi),
        n(yi),
        n(yi)
    );
    let mut s = String::new();
    let _ = writeln!(s, "<!-- {provenance} -->");
    let _ = writeln!(
        s,
        r#"<!-- The cat robot of "Effect of Swing Legs on Turning Motion of a Free-Falling Cat Robot",
     as docs/model.md pins it down: frames, axes and signs, masses and inertias (SI units).
     Servos 2 and 3 swing the legs, 5 and 9 twist the halves, 7 bends the waist.
     Each body's <inertial> is exact; the geoms are its collision shapes only. -->"#
    );
    let _ = writeln!(
        s,
        r#"<mujoco model="catrobot">
<compiler angle="radian" autolimits="true"/>
<option gravity="0 0 -9.81" timestep="0.0002" integrator="implicitfast"/>
<default>
<default class="body">
<geom contype="1" conaffinity="0" friction="{fr} 0.005 0.0001" density="0"/>
</default>
</default>
<worldbody>
<geom name="ground" type="plane" size="0 0 0.05" contype="0" conaffinity="1" friction="{fr} 0.005 0.0001"/>
<body name="front_torso" pos="0 0 {z}">
<freejoint name="root"/>
{front}
{fore}
<body name="front_yoke">
<joint name="q5" type="hinge" axis="-1 0 0"/>
{yoke}
<body name="back_yoke" quat="0 0 0 1">
<joint name="q7" type="hinge" axis="0 1 0" range="{b0} {b1}"/>
{yoke}
<body name="back_torso">
<joint name="q9" type="hinge" axis="-1 0 0"/>
{back}
{hind}
</body>
</body>
</body>
</body>
</worldbody>"#,
        fr = n(cfg.landing.friction),
        z = n(cfg.height_m),
        front = torso("front_torso"),
        fore = legs("fore_legs", "q2"),
        b0 = n(bend_range[0]),
        b1 = n(bend_range[1]),
        back = torso("back_torso"),
        hind = legs("hind_legs", "q3"),
    );
    // The servos: a PD at each joint, torque-limited by the stall torque
    // (the legs' through their gear, joint rate = servo rate / gear).
    let _ = writeln!(s, "<actuator>");
    for (servo, joint, limit) in [
        (2, "q2", cfg.landing.stall_torque_nm * gear),
        (3, "q3", cfg.landing.stall_torque_nm * gear),
        (5, "q5", cfg.landing.stall_torque_nm),
        (7, "q7", cfg.landing.stall_torque_nm),
        (9, "q9", cfg.landing.stall_torque_nm),
    ] {
        let _ = writeln!(
            s,
            r#"<position name="servo{servo}" joint="{joint}" kp="{}" kv="{}" forcerange="{} {}"/>"#,
            n(cfg.landing.stiffness_nm_per_rad),
            n(cfg.landing.damping_nms_per_rad),
            n(-limit),
            n(limit)
        );
    }
    let _ = writeln!(s, "</actuator>\n</mujoco>");
    Ok(s)
}

/// `model` as URDF, the same tree as [`mjcf`], with `provenance` in a
/// comment after the XML declaration. The servos' stall torque (the legs'
/// through their gear) and rate limit are the joints' `effort` and
/// `velocity`; there is no ground, and no spring.
pub fn urdf(
    model: &RobotModel,
    cfg: &DescriptionConfig,
    provenance: &str,
) -> Result<String, DescriptionError> {
    let mp = checked(model, cfg)?;
    if model.gear.is_some() {
        return Err(DescriptionError::Gear);
    }
    let (hh, rr) = (mp.torso_length, mp.torso_radius);
    let (r, h) = (mp.leg_radius, mp.leg_length);
    let (ti, li) = (mp.inertia_body[0], mp.inertia_body[2]);
    let gear = model.servos.leg_gear_ratio;
    let rate = model.servos.rate_limit_rad_s;
    let (y, yi) = (
        cfg.landing.yoke_mass_kg,
        yoke_inertia(cfg.landing.yoke_mass_kg),
    );
    let inertial = |x: f64, z: f64, m: f64, i: nalgebra::Vector3<f64>| {
        format!(
            r#"<inertial><origin xyz="{} 0 {}"/><mass value="{}"/><inertia ixx="{}" ixy="0" ixz="0" iyy="{}" iyz="0" izz="{}"/></inertial>"#,
            n(x),
            n(z),
            n(m),
            n(i.x),
            n(i.y),
            n(i.z)
        )
    };
    let torso = |name: &str| {
        format!(
            r#"<link name="{name}">
{}
<collision><origin xyz="{} 0 0" rpy="0 {} 0"/><geometry><cylinder radius="{}" length="{}"/></geometry></collision>
</link>"#,
            inertial(hh / 2.0, 0.0, model.torso.mass_kg, ti),
            n(hh / 2.0),
            n(std::f64::consts::FRAC_PI_2),
            n(rr),
            n(hh)
        )
    };
    let legs = |name: &str| {
        let off = rr - r;
        let leg = |side: f64| {
            format!(
                r#"<collision><origin xyz="0 {} {}"/><geometry><cylinder radius="{}" length="{}"/></geometry></collision>"#,
                n(side * off),
                n(-h / 2.0),
                n(r),
                n(h)
            )
        };
        format!(
            "<link name=\"{name}\">\n{}\n{}\n{}\n</link>",
            inertial(0.0, -h / 2.0, model.legs.mass_kg, li),
            leg(1.0),
            leg(-1.0)
        )
    };
    let yoke = |name: &str| {
        format!(
            "<link name=\"{name}\">\n{}\n</link>",
            inertial(0.0, 0.0, y, nalgebra::Vector3::repeat(yi))
        )
    };
    // (name, type, parent, child, xyz, rpy, axis, servo index, limits)
    let leg_pivot = format!("{} 0 {}", n(hh - r), n(-(rr + r)));
    let joints = [
        (
            "q2",
            "revolute",
            "front_torso",
            "fore_legs",
            leg_pivot.clone(),
            "0 0 0".to_string(),
            "0 -1 0",
            0,
            Some(model.limits.leg_swing_rad),
        ),
        (
            "q5",
            "continuous",
            "front_torso",
            "front_yoke",
            "0 0 0".into(),
            "0 0 0".into(),
            "-1 0 0",
            2,
            None,
        ),
        (
            "q7",
            "revolute",
            "front_yoke",
            "back_yoke",
            "0 0 0".into(),
            format!("0 0 {}", n(std::f64::consts::PI)),
            "0 1 0",
            3,
            Some(model.limits.waist_bend_rad),
        ),
        (
            "q9",
            "continuous",
            "back_yoke",
            "back_torso",
            "0 0 0".into(),
            "0 0 0".into(),
            "-1 0 0",
            4,
            None,
        ),
        (
            "q3",
            "revolute",
            "back_torso",
            "hind_legs",
            leg_pivot,
            "0 0 0".into(),
            "0 -1 0",
            1,
            Some(model.limits.leg_swing_rad),
        ),
    ];
    let mut s = String::new();
    let _ = writeln!(s, r#"<?xml version="1.0"?>"#);
    let _ = writeln!(s, "<!-- {provenance} -->");
    let _ = writeln!(
        s,
        r#"<!-- The cat robot of docs/model.md (SI units): the front torso is the base link.
     Servos 2 and 3 swing the legs, 5 and 9 twist the halves, 7 bends the waist. -->
<robot name="catrobot">"#
    );
    for link in [
        torso("front_torso"),
        legs("fore_legs"),
        yoke("front_yoke"),
        yoke("back_yoke"),
        torso("back_torso"),
        legs("hind_legs"),
    ] {
        let _ = writeln!(s, "{link}");
    }
    for (name, kind, parent, child, xyz, rpy, axis, servo, limits) in joints {
        // The servo's rate limit and stall torque, at the joint.
        let g = if servo < 2 { gear } else { 1.0 };
        let (effort, velocity) = (cfg.landing.stall_torque_nm * g, rate[servo] / g);
        let limit = match limits {
            Some([lo, hi]) => format!(
                r#"<limit lower="{}" upper="{}" effort="{}" velocity="{}"/>"#,
                n(lo),
                n(hi),
                n(effort),
                n(velocity)
            ),
            None => format!(
                r#"<limit effort="{}" velocity="{}"/>"#,
                n(effort),
                n(velocity)
            ),
        };
        let _ = writeln!(
            s,
            r#"<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/><origin xyz="{xyz}" rpy="{rpy}"/><axis xyz="{axis}"/>{limit}</joint>"#
        );
    }
    let _ = writeln!(s, "</robot>");
    Ok(s)
}

/// The robot's total mass (kg), centre of mass (m) and inertia about it
/// (kg m²) at shape `q` (q2, q3, q5, q7, q9, rad), in the front torso's
/// frame F with its origin at O, the yokes included as point masses at O
/// with [`yoke_inertia`]: what an engine loading [`mjcf`] computes with
/// every joint locked.
pub fn mass_properties(
    model: &RobotModel,
    q: [f64; 5],
    yoke_mass_kg: f64,
) -> (f64, nalgebra::Vector3<f64>, nalgebra::Matrix3<f64>) {
    use crate::dynamics::{MassProperties, ShapeFrame, ShapeMotion, FRONT};
    use nalgebra::Matrix3;
    let mp = MassProperties::new(model);
    let frame = ShapeFrame::new(
        &mp,
        &ShapeMotion {
            q,
            ..Default::default()
        },
    );
    // Add the yokes at O to the four bodies, in S.
    let total = mp.total_mass + 2.0 * yoke_mass_kg;
    let com_s = frame.com * (mp.total_mass / total);
    let shift = |m: f64, rho: nalgebra::Vector3<f64>| {
        m * (Matrix3::from_diagonal_element(rho.norm_squared()) - rho * rho.transpose())
    };
    let d = frame.com - com_s;
    let mut inertia_s = frame.inertia_locked + shift(mp.total_mass, d);
    inertia_s += 2.0 * (Matrix3::from_diagonal_element(yoke_inertia(yoke_mass_kg)))
        + shift(2.0 * yoke_mass_kg, -com_s);
    // Into F's frame (its origin at O too).
    let rot = frame.bodies[FRONT].rot;
    (
        total,
        rot.transpose() * com_s,
        rot.transpose() * inertia_s * rot,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_mjcf_names_every_servo_and_carries_the_exact_masses() {
        let model = RobotModel::paper();
        let xml = mjcf(&model, &DescriptionConfig::default(), "test").unwrap();
        assert!(xml.starts_with("<!-- test -->"));
        for joint in ["q2", "q3", "q5", "q7", "q9"] {
            assert!(
                xml.contains(&format!(r#"<joint name="{joint}""#)),
                "{joint}"
            );
        }
        assert!(xml.contains(r#"mass="2.0""#) && xml.contains(r#"mass="0.5""#));
        // The legs' servos reach the joint through their gear.
        let legs = model.servos.leg_gear_ratio;
        assert!(xml.contains(&format!(r#"forcerange="{:?} {:?}""#, -legs, legs)));
    }

    #[test]
    fn the_urdf_has_six_links_five_joints_and_the_servos_limits() {
        let model = RobotModel::paper();
        let xml = urdf(&model, &DescriptionConfig::default(), "test").unwrap();
        assert_eq!(xml.matches("<link ").count(), 6);
        assert_eq!(xml.matches("<joint ").count(), 5);
        assert_eq!(xml.matches(r#"type="continuous""#).count(), 2);
        let legs = model.servos.leg_gear_ratio;
        assert!(xml.contains(&format!(r#"effort="{legs:?}""#)));
        assert!(xml.contains("<!-- test -->"));
    }

    #[test]
    fn the_locked_mass_properties_add_the_yokes_at_the_waist() {
        let model = RobotModel::paper();
        let (m0, c0, i0) = mass_properties(&model, [0.3, 0.2, 0.1, 1.0, -0.4], 0.0);
        let (m1, c1, i1) = mass_properties(&model, [0.3, 0.2, 0.1, 1.0, -0.4], 0.05);
        assert!((m0 - 5.0).abs() < 1e-12 && (m1 - 5.1).abs() < 1e-12);
        // Mass at O pulls the centre of mass toward O, in proportion.
        assert!(((c1 * m1) - (c0 * m0)).norm() < 1e-12);
        // Symmetric, and larger with the yokes than without.
        assert!((i1 - i1.transpose()).norm() < 1e-15);
        assert!((i1 - i0).trace() > 0.0);
    }

    #[test]
    fn what_the_format_cannot_carry_is_refused_by_name() {
        let model = RobotModel::paper();
        for (field, cfg) in [
            (
                "yoke_mass_kg",
                DescriptionConfig {
                    landing: LandingConfig {
                        yoke_mass_kg: 0.0,
                        ..Default::default()
                    },
                    ..Default::default()
                },
            ),
            (
                "friction",
                DescriptionConfig {
                    landing: LandingConfig {
                        friction: f64::NAN,
                        ..Default::default()
                    },
                    ..Default::default()
                },
            ),
        ] {
            let e = mjcf(&model, &cfg, "").unwrap_err().to_string();
            assert!(e.contains(field), "{e}");
        }
        let mut flat = model;
        flat.legs.length_m = 0.0;
        let e = mjcf(&flat, &DescriptionConfig::default(), "")
            .unwrap_err()
            .to_string();
        assert!(e.contains("legs.length_m"), "{e}");
    }
}
