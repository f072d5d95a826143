//! A picture of the robot: its six cylinders (two torso halves, four legs)
//! ray-cast from a fixed camera, shaded, over a checkered ground with their
//! shadows, into an RGB image.
//!
//! Written by hand: the scene is six cylinders and a plane, and a ray caster
//! of them is a page of code, where a rendering crate (a GPU one, or a scene
//! graph) would add a window system or a graphics driver that these CPU
//! machines do not have. The same picture serves `policies animate` and the
//! Python env's `render()`.
//!
//! Frames: world z up, the ground at z = 0, lengths in m. Body poses are
//! (centre of mass, rotation into world axes) as [`crate::Flight::body_position`]
//! and [`crate::Flight::body_rotation`] give them; the rapier robot's are the same.

use crate::dynamics::{BACK, FRONT};
use crate::model::RobotModel;
use nalgebra::{Matrix3, Vector3};

/// The poses of the four bodies ([`crate::dynamics::BODY_NAMES`]' order):
/// centre of mass (world, m) and rotation taking body axes into world axes.
pub type BodyPoses = [(Vector3<f64>, Matrix3<f64>); 4];

/// A solid cylinder, world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cylinder {
    pub centre: Vector3<f64>,
    /// Unit axis.
    pub axis: Vector3<f64>,
    pub half_length_m: f64,
    pub radius_m: f64,
    /// Index of its body in [`crate::dynamics::BODY_NAMES`].
    pub body: usize,
}

/// The robot's cylinders at `poses`: each torso half along its body's x
/// axis, centred on its centre of mass; each leg pair two legs along the
/// leg body's z axis, at ±(R − r) along its y axis (as the flight's
/// touch-down test and the rapier colliders place them). With a landing gear
/// each pair also has its crossbar and its two feet (short, wide cylinders
/// for the balls), on their stops; the legs' poses are then the flight's
/// (the centre of mass of legs, crossbar and feet).
pub fn cylinders(model: &RobotModel, poses: &BodyPoses) -> Vec<Cylinder> {
    cylinders_with_feet_in(model, poses, &[0.0; 4])
}

/// [`cylinders`], with each foot of a landing gear pushed in by
/// `compression_m` along its strut (fore left, fore right, hind left, hind
/// right, m), as the landing's [`crate::landing::LandingSample`] gives it.
pub fn cylinders_with_feet_in(
    model: &RobotModel,
    poses: &BodyPoses,
    compression_m: &[f64; 4],
) -> Vec<Cylinder> {
    let (rt, lt) = (model.torso.radius_m, model.torso.length_m);
    let (rl, ll) = (model.legs.radius_m, model.legs.length_m);
    // The legs' pose is their centre of mass, c from the pivot along d = −z.
    let c = crate::gear::leg_mass(model).com_from_pivot_m;
    let torso = |i: usize| Cylinder {
        centre: poses[i].0,
        axis: poses[i].1.column(0).into_owned(),
        half_length_m: 0.5 * lt,
        radius_m: rt,
        body: i,
    };
    let leg = |i: usize, s: f64| {
        let (p, r) = poses[i];
        let centre = match model.gear {
            None => p,
            Some(_) => p + (c - 0.5 * ll) * r.column(2),
        };
        Cylinder {
            centre: centre + s * (rt - rl) * r.column(1),
            axis: r.column(2).into_owned(),
            half_length_m: 0.5 * ll,
            radius_m: rl,
            body: i,
        }
    };
    let mut out = vec![
        torso(FRONT),
        torso(BACK),
        leg(2, -1.0),
        leg(2, 1.0),
        leg(3, -1.0),
        leg(3, 1.0),
    ];
    if let Some(g) = &model.gear {
        for (k, i) in [2, 3].into_iter().enumerate() {
            let (p, r) = poses[i];
            let (z, y) = (r.column(2).into_owned(), r.column(1).into_owned());
            out.push(Cylinder {
                centre: p - (ll - c) * z,
                axis: y,
                half_length_m: g.foot_offset_m,
                radius_m: crate::flight::CROSSBAR_RADIUS_M,
                body: i,
            });
            for (side, s) in [-1.0, 1.0].into_iter().enumerate() {
                let reach = g.foot_reach_m(ll) - compression_m[2 * k + side];
                out.push(Cylinder {
                    centre: p - (reach - c) * z + s * g.foot_offset_m * y,
                    axis: y,
                    half_length_m: 0.7 * g.foot_radius_m,
                    radius_m: g.foot_radius_m,
                    body: i,
                });
            }
        }
    }
    out
}

/// A pinhole camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    pub eye: Vector3<f64>,
    pub target: Vector3<f64>,
    /// Vertical field of view, degrees.
    pub fov_deg: f64,
}

impl Camera {
    /// The fixed camera of the animations: 3.4 m off, level with the middle
    /// of a 2 m drop, looking across the robot's long axis and a little along
    /// it, so that the whole fall and the landing stay in a 4:5 frame.
    pub const DROP: Camera = Camera {
        eye: Vector3::new(1.2, -3.2, 1.1),
        target: Vector3::new(0.0, 0.0, 1.05),
        fov_deg: 40.0,
    };
}

/// Body colours (RGB in [0, 1]): front half, back half, fore legs, hind legs.
const COLOURS: [[f64; 3]; 4] = [
    [0.85, 0.33, 0.10],
    [0.12, 0.47, 0.71],
    [0.93, 0.69, 0.13],
    [0.30, 0.69, 0.29],
];
const SKY: [f64; 3] = [0.93, 0.95, 0.98];

/// Draw `cylinders` from `camera` into a `width` × `height` RGB image
/// (row-major from the top, 3 bytes a pixel).
pub fn render(cylinders: &[Cylinder], camera: &Camera, width: usize, height: usize) -> Vec<u8> {
    let forward = (camera.target - camera.eye).normalize();
    let right = forward.cross(&Vector3::z()).normalize();
    let up = right.cross(&forward);
    let half_h = (0.5 * camera.fov_deg.to_radians()).tan();
    let half_w = half_h * width as f64 / height as f64;
    let light = Vector3::new(-0.4, -0.6, 1.0).normalize();
    let mut img = vec![0u8; width * height * 3];
    for py in 0..height {
        for px in 0..width {
            let u = (2.0 * (px as f64 + 0.5) / width as f64 - 1.0) * half_w;
            let v = (1.0 - 2.0 * (py as f64 + 0.5) / height as f64) * half_h;
            let dir = (forward + u * right + v * up).normalize();
            let colour = shade(cylinders, &camera.eye, &dir, &light);
            let k = (py * width + px) * 3;
            for c in 0..3 {
                img[k + c] = (colour[c].clamp(0.0, 1.0) * 255.0).round() as u8;
            }
        }
    }
    img
}

fn shade(
    cyls: &[Cylinder],
    eye: &Vector3<f64>,
    dir: &Vector3<f64>,
    light: &Vector3<f64>,
) -> [f64; 3] {
    let hit = cyls
        .iter()
        .filter_map(|c| hit_cylinder(c, eye, dir).map(|(t, n)| (t, n, c.body)))
        .min_by(|a, b| a.0.total_cmp(&b.0));
    let ground_t = (dir.z < 0.0).then(|| -eye.z / dir.z);
    match (hit, ground_t) {
        (Some((t, n, body)), g) if g.is_none_or(|g| t < g) => {
            let n = if n.dot(dir) > 0.0 { -n } else { n };
            let diffuse = n.dot(light).max(0.0);
            let rim = 0.15 * (1.0 - n.dot(&-dir).max(0.0));
            COLOURS[body].map(|c| c * (0.35 + 0.65 * diffuse) + rim)
        }
        (_, Some(t)) => {
            let p = eye + t * dir;
            let checker = ((p.x / 0.25).floor() + (p.y / 0.25).floor()).rem_euclid(2.0);
            let base = 0.78 + 0.08 * checker;
            let lit = if cyls.iter().any(|c| hit_cylinder(c, &p, light).is_some()) {
                0.6
            } else {
                1.0
            };
            // Fade to the sky with distance.
            let fade = (t / 12.0).min(1.0);
            std::array::from_fn(|k| base * lit * (1.0 - fade) + SKY[k] * fade)
        }
        _ => SKY,
    }
}

/// The nearest hit of the ray `o + t d` (t > 0, `d` unit) on the solid
/// cylinder `c`: (t, outward normal).
fn hit_cylinder(c: &Cylinder, o: &Vector3<f64>, d: &Vector3<f64>) -> Option<(f64, Vector3<f64>)> {
    let oc = o - c.centre;
    // Bounding sphere first: most rays miss by far.
    let bound = c.half_length_m.hypot(c.radius_m);
    let b = oc.dot(d);
    if oc.norm_squared() - b * b > bound * bound {
        return None;
    }
    let a_d = d.dot(&c.axis);
    let a_o = oc.dot(&c.axis);
    let dp = d - a_d * c.axis;
    let op = oc - a_o * c.axis;
    let mut best: Option<(f64, Vector3<f64>)> = None;
    let mut take = |t: f64, n: Vector3<f64>| {
        if t > 1e-9 && best.is_none_or(|(bt, _)| t < bt) {
            best = Some((t, n));
        }
    };
    // The side: |op + t dp| = r, within the length.
    let qa = dp.norm_squared();
    if qa > 1e-12 {
        let qb = op.dot(&dp);
        let qc = op.norm_squared() - c.radius_m * c.radius_m;
        let disc = qb * qb - qa * qc;
        if disc >= 0.0 {
            for t in [(-qb - disc.sqrt()) / qa, (-qb + disc.sqrt()) / qa] {
                let along = a_o + t * a_d;
                if along.abs() <= c.half_length_m {
                    take(t, (op + t * dp) / c.radius_m);
                }
            }
        }
    }
    // The caps.
    if a_d.abs() > 1e-12 {
        for s in [-1.0, 1.0] {
            let t = (s * c.half_length_m - a_o) / a_d;
            if (op + t * dp).norm_squared() <= c.radius_m * c.radius_m {
                take(t, s * c.axis);
            }
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    fn upright_at(z: f64) -> [Cylinder; 1] {
        [Cylinder {
            centre: Vector3::new(0.0, 0.0, z),
            axis: Vector3::z(),
            half_length_m: 0.5,
            radius_m: 0.1,
            body: 0,
        }]
    }

    #[test]
    fn a_ray_meets_the_side_and_the_caps_where_geometry_says() {
        let c = upright_at(0.0)[0];
        let (t, n) = hit_cylinder(&c, &Vector3::new(-2.0, 0.0, 0.2), &Vector3::x()).unwrap();
        assert!((t - 1.9).abs() < 1e-12 && (n - -Vector3::x()).norm() < 1e-12);
        let (t, n) = hit_cylinder(&c, &Vector3::new(0.05, 0.0, 3.0), &-Vector3::z()).unwrap();
        assert!((t - 2.5).abs() < 1e-12 && (n - Vector3::z()).norm() < 1e-12);
        assert!(hit_cylinder(&c, &Vector3::new(-2.0, 0.0, 0.6), &Vector3::x()).is_none());
        assert!(hit_cylinder(&c, &Vector3::new(-2.0, 0.2, 0.0), &Vector3::x()).is_none());
    }

    #[test]
    fn the_robot_is_drawn_where_it_is_and_casts_a_shadow() {
        let cam = Camera::DROP;
        let (w, h) = (80, 60);
        let sky = render(&[], &cam, w, h);
        let with = render(&upright_at(1.0), &cam, w, h);
        let changed =
            |a: &[u8], b: &[u8]| a.chunks(3).zip(b.chunks(3)).filter(|(x, y)| x != y).count();
        let n = changed(&sky, &with);
        assert!(n > 20 && n < w * h / 4, "{n} pixels changed");
        // Lowered onto the ground, it is drawn lower and its shadow moves.
        let low = render(&upright_at(0.5), &cam, w, h);
        let centroid_row = |img: &[u8]| {
            let rows: Vec<usize> = img
                .chunks(3)
                .zip(sky.chunks(3))
                .enumerate()
                .filter(|(_, (x, y))| x != y)
                .map(|(i, _)| i / w)
                .collect();
            rows.iter().sum::<usize>() as f64 / rows.len() as f64
        };
        assert!(centroid_row(&low) > centroid_row(&with) + 3.0);
    }
}
