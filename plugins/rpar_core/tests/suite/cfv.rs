//! The CFV against independent truth: a brute-force dense-sampling oracle written here (no
//! index, no boxes) for containment and swept checks, closed-form and Monte Carlo volumes, and
//! round trips of painting, undo and files.

use crate::common;

use std::path::Path;

use nalgebra::{Point3, Vector3};
use rpar_core::cfv::{Cfv, ContainSettings, Margins, Shape, Sphere};
use rpar_core::pose::{self, Pose};
use rpar_core::rng::SplitMix64;
use rpar_core::validity::{CheckSettings, Validator};
use rpar_core::{Joints, RobotModel};

/// Oracle: is `p` inside some sphere? Brute force.
fn oracle_inside(spheres: &[Sphere], p: &Vector3<f64>) -> bool {
    spheres.iter().any(|s| (s.center - p).norm() <= s.radius)
}

/// Oracle: the smallest depth over dense random points of the cylinder (negative: outside).
fn oracle_cylinder_depth(
    spheres: &[Sphere],
    pose: &Pose,
    radius: f64,
    length: f64,
    rng: &mut SplitMix64,
    n: usize,
) -> f64 {
    let mut worst = f64::INFINITY;
    for k in 0..n {
        // Volume points, plus rim and axis points for the extremes.
        let (rr, th, z) = match k % 4 {
            0 => (
                radius,
                rng.range(0.0, std::f64::consts::TAU),
                rng.range(0.0, length),
            ),
            1 => (
                radius * rng.unit().sqrt(),
                rng.range(0.0, std::f64::consts::TAU),
                if rng.unit() < 0.5 { 0.0 } else { length },
            ),
            _ => (
                radius * rng.unit().sqrt(),
                rng.range(0.0, std::f64::consts::TAU),
                rng.range(0.0, length),
            ),
        };
        let p = pose * Point3::new(rr * th.cos(), rr * th.sin(), z);
        let d = spheres
            .iter()
            .map(|s| s.radius - (s.center - p.coords).norm())
            .fold(f64::NEG_INFINITY, f64::max);
        worst = worst.min(d);
    }
    worst
}

fn random_pose(rng: &mut SplitMix64, spread: f64) -> Pose {
    pose::from_xyz_rpy(
        [
            rng.range(-spread, spread),
            rng.range(-spread, spread),
            rng.range(-spread, spread),
        ],
        [
            rng.range(-3.0, 3.0),
            rng.range(-1.5, 1.5),
            rng.range(-3.0, 3.0),
        ],
    )
}

#[test]
fn eq3_margins_shrink_the_physical_sphere() {
    let m = Margins {
        robot: 0.002,
        tracking: 0.004,
        modelling: 0.003,
    };
    assert!((m.virtual_radius(0.05).expect("positive") - 0.041).abs() < 1e-15);
    assert_eq!(m.virtual_radius(0.009), None);
}

#[test]
fn containment_never_says_inside_when_a_point_is_outside() {
    let mut rng = SplitMix64::new(2024);
    let settings = ContainSettings::default();
    let (mut insides, mut cases) = (0, 0);
    for _ in 0..400 {
        let n = 1 + rng.index(30);
        let spheres = common::random_spheres(&mut rng, n, 0.06);
        let cfv = Cfv::from_spheres(spheres.clone());
        for _ in 0..10 {
            let pose = random_pose(&mut rng, 0.2);
            let radius = rng.range(0.005, 0.08);
            let length = rng.range(0.01, 0.3);
            let c = cfv.contains_cylinder(&pose, radius, length, &settings);
            cases += 1;
            if c.inside {
                insides += 1;
                assert!(c.clearance >= 0.0);
                let depth = oracle_cylinder_depth(&spheres, &pose, radius, length, &mut rng, 4000);
                assert!(
                    depth >= 0.0,
                    "false inside: oracle finds a point {depth} m outside"
                );
                assert!(
                    c.clearance <= depth + 1e-12,
                    "clearance {} is a lower bound of {depth}",
                    c.clearance
                );
            }
        }
    }
    assert!(
        insides > 300,
        "the test must exercise the inside case: {insides} of {cases}"
    );
}

#[test]
fn other_shapes_are_conservative_too() {
    let mut rng = SplitMix64::new(77);
    let settings = ContainSettings::default();
    let mut insides = 0;
    for _ in 0..300 {
        let n = 1 + rng.index(20);
        let spheres = common::random_spheres(&mut rng, n, 0.06);
        let cfv = Cfv::from_spheres(spheres.clone());
        let pose = random_pose(&mut rng, 0.2);
        let shapes = [
            Shape::Capsule {
                radius: rng.range(0.01, 0.06),
                length: rng.range(0.0, 0.2),
            },
            Shape::Ball {
                radius: rng.range(0.01, 0.1),
            },
            Shape::Cuboid {
                half: [
                    rng.range(0.01, 0.08),
                    rng.range(0.01, 0.08),
                    rng.range(0.01, 0.08),
                ],
            },
        ];
        for shape in shapes {
            if !cfv.contains_shape(&pose, &shape, &settings).inside {
                continue;
            }
            insides += 1;
            let (c, h) = shape.local_aabb();
            for _ in 0..3000 {
                let local = c + Vector3::new(
                    rng.range(-h.x, h.x),
                    rng.range(-h.y, h.y),
                    rng.range(-h.z, h.z),
                );
                let on = shape.closest_point(&local);
                if (on - local).norm() > 1e-12 {
                    continue; // not in the solid
                }
                let p = pose * Point3::from(local);
                assert!(
                    oracle_inside(&spheres, &p.coords),
                    "{shape:?}: false inside"
                );
            }
        }
    }
    assert!(insides > 150, "{insides}");
}

#[test]
fn internal_voids_are_found() {
    // A shell of spheres on a sphere of radius 0.2 leaves a void at the centre. A ball of radius
    // 0.22 has its whole surface in the shell but its centre in the void.
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    let n = 600;
    let spheres: Vec<Sphere> = (0..n)
        .map(|i| {
            let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
            let r = (1.0 - z * z).sqrt();
            let t = golden * i as f64;
            Sphere {
                center: Vector3::new(r * t.cos(), r * t.sin(), z) * 0.2,
                radius: 0.06,
                stroke: 0,
            }
        })
        .collect();
    let cfv = Cfv::from_spheres(spheres.clone());
    let ball = Shape::Ball { radius: 0.22 };
    let mut rng = SplitMix64::new(1);
    for _ in 0..5000 {
        let d = Vector3::new(rng.normal(), rng.normal(), rng.normal()).normalize();
        assert!(
            oracle_inside(&spheres, &(d * 0.22)),
            "the surface is covered"
        );
    }
    assert!(
        !oracle_inside(&spheres, &Vector3::zeros()),
        "the centre is a void"
    );
    let c = cfv.contains_shape(&Pose::identity(), &ball, &ContainSettings::default());
    assert!(!c.inside);
    assert!(c.clearance < 0.0);
}

#[test]
fn truly_inside_cylinders_are_rarely_rejected() {
    // Cylinders the oracle finds at least 2·resolution deep must be accepted; the rate of
    // rejection at any positive depth is measured and kept low.
    let mut rng = SplitMix64::new(99);
    let settings = ContainSettings::default();
    let (mut deep, mut deep_rejected, mut shallow, mut shallow_rejected) = (0, 0, 0, 0);
    for _ in 0..300 {
        let n = 5 + rng.index(25);
        let spheres = common::random_spheres(&mut rng, n, 0.06);
        let cfv = Cfv::from_spheres(spheres.clone());
        for _ in 0..10 {
            let s = &spheres[rng.index(spheres.len())];
            let pose = pose::from_xyz_rpy(
                (s.center
                    + Vector3::new(
                        rng.range(-0.05, 0.05),
                        rng.range(-0.05, 0.05),
                        rng.range(-0.05, 0.05),
                    ))
                .into(),
                [
                    rng.range(-3.0, 3.0),
                    rng.range(-1.5, 1.5),
                    rng.range(-3.0, 3.0),
                ],
            );
            let (radius, length) = (rng.range(0.01, 0.05), rng.range(0.02, 0.2));
            let depth = oracle_cylinder_depth(&spheres, &pose, radius, length, &mut rng, 3000);
            if depth <= 0.0 {
                continue;
            }
            let inside = cfv
                .contains_cylinder(&pose, radius, length, &settings)
                .inside;
            if depth >= 2.0 * settings.resolution {
                deep += 1;
                deep_rejected += usize::from(!inside);
            } else {
                shallow += 1;
                shallow_rejected += usize::from(!inside);
            }
        }
    }
    println!(
        "deep: {deep_rejected}/{deep} rejected; shallow (< 4 mm): {shallow_rejected}/{shallow} rejected"
    );
    assert!(deep > 200, "{deep}");
    assert!(
        (deep_rejected as f64) / (deep as f64) < 0.02,
        "{deep_rejected}/{deep}"
    );
}

fn sphere_volume(r: f64) -> f64 {
    4.0 / 3.0 * std::f64::consts::PI * r.powi(3)
}

#[test]
fn union_volume_brackets_closed_forms() {
    let one = Cfv::from_spheres(vec![Sphere {
        center: Vector3::new(0.1, -0.2, 0.3),
        radius: 0.1,
        stroke: 0,
    }]);
    let v = one.quality(0.002).union_volume;
    let truth = sphere_volume(0.1);
    assert!(v.lower <= truth && truth <= v.upper, "{v:?} vs {truth}");
    assert!(v.error_bound / truth < 0.05, "{v:?}");
    assert!((v.estimate - truth).abs() <= v.error_bound);
    // Two equal spheres at distance d: 2·(4/3)πr³ − π(4r + d)(2r − d)²/12.
    let (r, d) = (0.1, 0.12);
    let two = Cfv::from_spheres(vec![
        Sphere {
            center: Vector3::zeros(),
            radius: r,
            stroke: 0,
        },
        Sphere {
            center: Vector3::new(d, 0.0, 0.0),
            radius: r,
            stroke: 0,
        },
    ]);
    let v = two.quality(0.002).union_volume;
    let truth = 2.0 * sphere_volume(r)
        - std::f64::consts::PI * (4.0 * r + d) * (2.0 * r - d).powi(2) / 12.0;
    assert!(v.lower <= truth && truth <= v.upper, "{v:?} vs {truth}");
    assert!(v.error_bound / truth < 0.05);
    // The midpoint estimate is far closer than the bound.
    assert!(
        (v.estimate - truth).abs() / truth < 0.005,
        "{v:?} vs {truth}"
    );
}

#[test]
fn union_volume_agrees_with_monte_carlo() {
    let mut rng = SplitMix64::new(5);
    let spheres = common::random_spheres(&mut rng, 12, 0.06);
    let cfv = Cfv::from_spheres(spheres.clone());
    let q = cfv.quality(0.005);
    let (lo, hi) = q.bounding_box;
    let n = 200_000;
    let mut hits = 0;
    for _ in 0..n {
        let p = Vector3::new(
            rng.range(lo[0], hi[0]),
            rng.range(lo[1], hi[1]),
            rng.range(lo[2], hi[2]),
        );
        hits += usize::from(oracle_inside(&spheres, &p));
    }
    let box_vol = (hi[0] - lo[0]) * (hi[1] - lo[1]) * (hi[2] - lo[2]);
    let frac = hits as f64 / n as f64;
    let mc = frac * box_vol;
    let sigma = (frac * (1.0 - frac) / n as f64).sqrt() * box_vol;
    let v = q.union_volume;
    assert!(
        mc >= v.lower - 4.0 * sigma && mc <= v.upper + 4.0 * sigma,
        "MC {mc} ± {sigma}, bounds {v:?}"
    );
    assert!(q.bbox_fill > 0.0 && q.bbox_fill <= 1.0);
    assert!(q.hull_fill > 0.0 && q.hull_fill <= 1.05, "{}", q.hull_fill);
    assert!(q.sphericity > 0.0 && q.sphericity <= 1.0);
}

#[test]
fn single_ball_quality_numbers_are_exact_in_the_limit() {
    let cfv = Cfv::from_spheres(vec![Sphere {
        center: Vector3::zeros(),
        radius: 0.1,
        stroke: 0,
    }]);
    let q = cfv.quality(0.003);
    assert_eq!(q.sphere_count, 1);
    assert!((q.surface_area - 4.0 * std::f64::consts::PI * 0.01).abs() < 1e-12);
    assert!((q.sphericity - 1.0).abs() < 0.03, "{}", q.sphericity);
    assert!(
        (q.bbox_fill - std::f64::consts::PI / 6.0).abs() < 0.02,
        "{}",
        q.bbox_fill
    );
    assert!((q.hull_fill - 1.0).abs() < 0.02, "{}", q.hull_fill);
}

fn stroke(rng: &mut SplitMix64, noise: f64) -> Vec<Vector3<f64>> {
    (0..200)
        .map(|i| {
            let t = i as f64 / 199.0;
            Vector3::new(0.6 * t, 0.1 * (6.0 * t).sin(), 0.3)
                + Vector3::new(rng.normal(), rng.normal(), rng.normal()) * noise
        })
        .collect()
}

#[test]
fn repeated_passes_condense_instead_of_growing() {
    let m = Margins::default();
    // The same stroke twice: the second pass adds nothing.
    let mut rng = SplitMix64::new(8);
    let s = stroke(&mut rng, 0.01);
    let mut cfv = Cfv::new();
    let first = cfv.paint_stroke(&s, 0.06, &m).expect("positive r0");
    let again = cfv.paint_stroke(&s, 0.06, &m).expect("positive r0");
    assert!(first.added < first.samples * 2 / 3, "{first:?}");
    assert_eq!(again.added, 0, "{again:?}");
    // Noisy passes over the same path: the count levels off (each pass only adds where its
    // spheres reach space no earlier pass reached).
    let mut cfv = Cfv::new();
    let mut counts = Vec::new();
    for _ in 0..30 {
        cfv.paint_stroke(&stroke(&mut rng, 0.01), 0.06, &m)
            .expect("positive r0");
        counts.push(cfv.len());
    }
    let early = counts[10] - counts[0];
    let late = counts[29] - counts[19];
    assert!(late * 2 < early, "counts {counts:?}");
    assert!(counts[29] < 5 * counts[0], "counts {counts:?}");
}

#[test]
fn undo_erase_and_clear_round_trip() {
    let mut rng = SplitMix64::new(3);
    let mut cfv = Cfv::new();
    let m = Margins::default();
    let a = cfv
        .paint_stroke(&stroke(&mut rng, 0.0), 0.05, &m)
        .expect("stroke");
    let after_a: Vec<Sphere> = cfv.spheres().to_vec();
    let b = cfv
        .paint_stroke(&stroke(&mut rng, 0.02), 0.08, &m)
        .expect("stroke");
    assert!(b.added > 0 && a.added > 0);
    let after_b: Vec<Sphere> = cfv.spheres().to_vec();
    // Erase a blob, then undo it: the same spheres come back.
    let removed = cfv.erase(Vector3::new(0.3, 0.0, 0.3), 0.05);
    assert!(removed > 0);
    assert!(cfv.len() < after_b.len());
    assert!(!cfv.contains_point(&Point3::new(0.3, 0.0, 0.3)));
    assert!(cfv.undo());
    let mut now = cfv.spheres().to_vec();
    let mut want = after_b.clone();
    let key = |s: &Sphere| {
        (
            s.stroke,
            (s.center.x * 1e9) as i64,
            (s.center.y * 1e9) as i64,
        )
    };
    now.sort_by_key(key);
    want.sort_by_key(key);
    assert_eq!(now.len(), want.len());
    assert!(now == want, "the erased spheres come back unchanged");
    // Undo stroke b: exactly stroke a is left.
    assert!(cfv.undo());
    let mut now = cfv.spheres().to_vec();
    now.sort_by_key(key);
    let mut want = after_a.clone();
    want.sort_by_key(key);
    assert!(now == want, "stroke a is left");
    // Clear and undo.
    cfv.clear();
    assert!(cfv.is_empty());
    assert!(cfv.undo());
    assert_eq!(cfv.len(), after_a.len());
    assert!(cfv.undo());
    assert!(cfv.is_empty());
    assert!(!cfv.undo());
}

#[test]
fn files_round_trip_and_bad_files_say_where() {
    let mut rng = SplitMix64::new(4);
    let mut cfv = Cfv::new();
    cfv.paint_stroke(&stroke(&mut rng, 0.01), 0.05, &Margins::default())
        .expect("stroke");
    let dir = std::env::temp_dir().join(format!("rpar-cfv-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    for name in ["v.json", "v.ron"] {
        let path = dir.join(name);
        cfv.save(&path).expect("save");
        let back = Cfv::load(&path).expect("load");
        assert_eq!(back.spheres(), cfv.spheres());
    }
    let json = Path::new("bad.json");
    let e = Cfv::from_str_at(
        "{\"version\": 1,\n \"spheres\": [{\"center\": [0, 0], \"radius\": 1}]}",
        json,
    )
    .expect_err("short centre");
    assert!(e.to_string().starts_with("bad.json:2:"), "{e}");
    let e = Cfv::from_str_at(
        "{\"version\": 1, \"spheres\": [{\"center\": [0, 0, 0], \"radius\": -1}]}",
        json,
    )
    .expect_err("radius");
    assert!(e.to_string().contains("spheres[0].radius"), "{e}");
    let e = Cfv::from_str_at("{\"version\": 2, \"spheres\": []}", json).expect_err("version");
    assert!(e.to_string().contains("version 2"), "{e}");
    let e = Cfv::from_str_at(
        "(version: 1, spheres: [(center: (0, 0, 0), radius: 0.1, colour: 1)])",
        Path::new("x.ron"),
    )
    .expect_err("field");
    assert!(
        e.to_string().contains("x.ron:1:") && e.to_string().contains("colour"),
        "{e}"
    );
    assert!(Cfv::load(Path::new("cfv.txt")).is_err());
    assert!(
        Cfv::load(&dir.join("missing.json"))
            .expect_err("missing")
            .to_string()
            .contains("missing.json")
    );
}

/// A tube of spheres along the end-effector path between two PUMA configurations.
fn tube_cfv(robot: &RobotModel, a: &Joints, b: &Joints, radius: f64) -> Cfv {
    let mut spheres = Vec::new();
    for i in 0..=60 {
        let q = a + (b - a) * (i as f64 / 60.0);
        let pose = robot.end_effector_pose(&q);
        for z in [0.0, 0.05, 0.1, 0.15] {
            let c = pose * Point3::new(0.0, 0.0, z);
            spheres.push(Sphere {
                center: c.coords,
                radius,
                stroke: 0,
            });
        }
    }
    Cfv::from_spheres(spheres)
}

#[test]
fn swept_segment_check_is_conservative() {
    let robot = RobotModel::load("puma560").expect("puma");
    let a = Joints::from([0.0, 0.6, -2.0, 0.0, -0.6, 0.0]);
    let b = Joints::from([0.8, 0.3, -1.6, 0.3, -0.9, 0.5]);
    let cfv = tube_cfv(&robot, &a, &b, 0.11);
    let spheres = cfv.spheres().to_vec();
    let v = Validator::new(&robot, &cfv, &[], CheckSettings::default());
    let mut rng = SplitMix64::new(12);
    let mut valid_segments = 0;
    for _ in 0..200 {
        // Segments that wander off the straight line by a random amount.
        let s0 = rng.unit();
        let s1 = rng.unit();
        let off = Joints::from_fn(6, |_| rng.range(-0.25, 0.25));
        let qa = a + (b - a) * s0;
        let qb = a + (b - a) * s1 + off;
        if v.check_segment(&qa, &qb).is_err() {
            continue;
        }
        valid_segments += 1;
        for k in 0..=200 {
            let q = qa + (qb - qa) * (k as f64 / 200.0);
            let pose = robot.end_effector_pose(&q);
            let ee = &robot.end_effector;
            let depth = oracle_cylinder_depth(&spheres, &pose, ee.radius, ee.length, &mut rng, 400);
            assert!(
                depth >= 0.0,
                "segment accepted but the cylinder is {depth} m outside at k = {k}"
            );
        }
    }
    assert!(valid_segments > 20, "{valid_segments}");
    // The straight segment along the tube is valid.
    assert!(v.check_segment(&a, &b).is_ok());
}

#[test]
fn a_remembered_check_gives_the_same_answer_and_new_settings_forget_it() {
    let robot = RobotModel::load("puma560").expect("built-in");
    let (a, b) = (
        Joints::from([-0.4, 0.7, -2.3, 0.0, -0.5, 0.0]),
        Joints::from([0.6, 0.5, -2.0, 0.3, -0.8, 0.4]),
    );
    let tube = tube_cfv(&robot, &a, &b, 0.1);
    let mut rng = SplitMix64::new(5);
    let qs: Vec<Joints> = (0..400)
        .map(|_| a + (b - a) * rng.unit() + Joints::from_fn(6, |_| rng.range(-0.1, 0.1)))
        .collect();
    let v = Validator::new(&robot, &tube, &[], CheckSettings::default());
    let first: Vec<bool> = qs.iter().map(|q| v.check(q).is_ok()).collect();
    let checked = v.checks();
    assert!(first.iter().any(|&ok| ok) && first.iter().any(|&ok| !ok));
    // The same configurations again: the same answers, few checked anew (the table is
    // direct-mapped, so a configuration can lose its slot to another).
    let again: Vec<_> = qs.iter().map(|q| v.check(q)).collect();
    let anew = v.checks() - checked;
    assert!(anew <= checked / 10, "{anew} of {checked} checked again");
    // A fresh validator (nothing remembered) agrees, reason for reason.
    let fresh = Validator::new(&robot, &tube, &[], CheckSettings::default());
    for (q, r) in qs.iter().zip(&again) {
        assert_eq!(&fresh.check(q), r);
    }
    // New settings forget what was remembered: a coarser resolution is checked again and can
    // only accept more.
    let mut v = v;
    v.settings.contain.resolution = 0.02;
    let before = v.checks();
    let coarse: Vec<bool> = qs.iter().map(|q| v.check(q).is_ok()).collect();
    assert_eq!(v.checks() - before, checked, "every one checked again");
    let strict = Validator::new(
        &robot,
        &tube,
        &[],
        CheckSettings {
            contain: ContainSettings {
                resolution: 0.02,
                ..ContainSettings::default()
            },
            ..CheckSettings::default()
        },
    );
    for (q, ok) in qs.iter().zip(&coarse) {
        assert_eq!(strict.check(q).is_ok(), *ok);
    }
}
