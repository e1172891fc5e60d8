//! The CFV proved after every edit: a session paints, erases, undoes a stroke, clears, undoes
//! the clear, loads a file and paints again, and after each step random cylinders, capsules and
//! balls checked with `contains_shape` (the depth field first, then the box cover) are compared
//! with a brute-force dense-sampling oracle over the spheres the CFV holds at that moment. The
//! depth field's incremental additions are checked the same way (its lower bound never above
//! the true depth), and so is a copy held by a plan job while the volume it came from is
//! replaced by a file: zero false "inside" anywhere.

use nalgebra::{Point3, Vector3};
use rpar_core::cfv::{Cfv, ContainSettings, Margins, Shape, Sphere};
use rpar_core::pose::{self, Pose};
use rpar_core::rng::SplitMix64;

/// Oracle: the smallest depth (negative: outside) over dense points of `shape` at `pose`,
/// sampled uniformly in its volume and on its surface, against `spheres` by brute force.
fn oracle_depth(spheres: &[Sphere], pose: &Pose, shape: &Shape, rng: &mut SplitMix64) -> f64 {
    let depth = |p: Point3<f64>| {
        spheres
            .iter()
            .map(|s| s.radius - (s.center - p.coords).norm())
            .fold(f64::NEG_INFINITY, f64::max)
    };
    let mut worst = f64::INFINITY;
    for k in 0..3000 {
        let on_surface = k % 2 == 0;
        let local = match *shape {
            Shape::Cylinder { radius, length } | Shape::Capsule { radius, length } => {
                let th = rng.range(0.0, std::f64::consts::TAU);
                let rr = if on_surface {
                    radius
                } else {
                    radius * rng.unit().sqrt()
                };
                let z = rng.range(0.0, length);
                let mut p = Vector3::new(rr * th.cos(), rr * th.sin(), z);
                if matches!(shape, Shape::Capsule { .. }) && k % 5 == 0 {
                    // A point of one of the end caps.
                    let d = unit_vector(rng) * radius * if on_surface { 1.0 } else { rng.unit() };
                    p = d + Vector3::new(0.0, 0.0, if rng.unit() < 0.5 { 0.0 } else { length });
                } else if matches!(shape, Shape::Cylinder { .. }) && k % 5 == 0 {
                    p.z = if rng.unit() < 0.5 { 0.0 } else { length };
                }
                p
            }
            Shape::Ball { radius } => {
                unit_vector(rng) * radius * if on_surface { 1.0 } else { rng.unit().cbrt() }
            }
            Shape::Cuboid { half } => Vector3::new(
                rng.range(-half[0], half[0]),
                rng.range(-half[1], half[1]),
                rng.range(-half[2], half[2]),
            ),
        };
        worst = worst.min(depth(pose * Point3::from(local)));
    }
    worst
}

fn unit_vector(rng: &mut SplitMix64) -> Vector3<f64> {
    loop {
        let v = Vector3::new(
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
        );
        let n = v.norm();
        if n > 1e-3 && n <= 1.0 {
            return v / n;
        }
    }
}

/// A stroke of probe samples along a segment, 2 cm apart.
fn stroke(from: [f64; 3], to: [f64; 3]) -> Vec<Vector3<f64>> {
    let (a, b) = (Vector3::from(from), Vector3::from(to));
    let n = ((b - a).norm() / 0.02).ceil().max(1.0) as usize;
    (0..=n)
        .map(|i| a + (b - a) * (i as f64 / n as f64))
        .collect()
}

/// Random shapes near the painted volume, checked against the oracle over the CFV's own
/// spheres; returns how many were found inside (the test must exercise that case).
fn prove(cfv: &Cfv, rng: &mut SplitMix64, step: &str) -> usize {
    let settings = ContainSettings::default();
    let mut inside = 0;
    for i in 0..150 {
        // About a sphere of the volume (an empty one: anywhere), from well inside to just past
        // its surface, so that both answers and the boundary are exercised.
        let centre = match cfv.spheres() {
            [] => Vector3::new(
                rng.range(-0.05, 0.45),
                rng.range(-0.2, 0.2),
                rng.range(0.1, 0.5),
            ),
            spheres => {
                let s = &spheres[rng.index(spheres.len())];
                s.center + unit_vector(rng) * s.radius * rng.range(0.0, 1.1)
            }
        };
        let pose = pose::from_xyz_rpy(
            [centre.x, centre.y, centre.z],
            [
                rng.range(-3.0, 3.0),
                rng.range(-1.5, 1.5),
                rng.range(-3.0, 3.0),
            ],
        );
        let shape = match i % 3 {
            0 => Shape::Cylinder {
                radius: rng.range(0.005, 0.04),
                length: rng.range(0.01, 0.12),
            },
            1 => Shape::Capsule {
                radius: rng.range(0.005, 0.04),
                length: rng.range(0.01, 0.12),
            },
            _ => Shape::Ball {
                radius: rng.range(0.005, 0.06),
            },
        };
        let c = cfv.contains_shape(&pose, &shape, &settings);
        if c.inside {
            inside += 1;
            let depth = oracle_depth(cfv.spheres(), &pose, &shape, rng);
            assert!(
                depth >= 0.0,
                "{step}: false inside for {shape:?}: a point {:.2} mm outside",
                -depth * 1e3
            );
        }
        // The depth field's bound at a point never claims more depth than there is.
        let p = pose.translation.vector;
        let truth = cfv
            .spheres()
            .iter()
            .map(|s| s.radius - (s.center - p).norm())
            .fold(f64::NEG_INFINITY, f64::max);
        assert!(
            cfv.field().lower_bound(&p) <= truth + 1e-12,
            "{step}: the depth field's bound is above the true depth at {p:?}"
        );
    }
    inside
}

#[test]
fn every_edit_leaves_a_cfv_with_no_false_inside() {
    let mut rng = SplitMix64::new(33);
    let margins = Margins::default();
    let mut cfv = Cfv::new();
    let mut insides = 0;
    // Three strokes: a column, a beam across and a second column, each added to the depth
    // field incrementally.
    for (i, (a, b)) in [
        ([0.0, 0.0, 0.1], [0.0, 0.0, 0.5]),
        ([0.0, 0.0, 0.45], [0.4, 0.0, 0.45]),
        ([0.4, 0.0, 0.1], [0.4, 0.0, 0.5]),
    ]
    .into_iter()
    .enumerate()
    {
        cfv.paint_stroke(&stroke(a, b), 0.10, &margins)
            .expect("a stroke");
        insides += prove(&cfv, &mut rng, &format!("after stroke {i}"));
    }
    let full = cfv.len();
    let removed = cfv.erase(Vector3::new(0.2, 0.0, 0.45), 0.03);
    assert!(removed > 0, "the brush meets the beam");
    assert_eq!(cfv.len(), full - removed);
    insides += prove(&cfv, &mut rng, "after an erase");
    assert!(cfv.undo(), "undo the erase");
    assert_eq!(cfv.len(), full);
    insides += prove(&cfv, &mut rng, "after undoing the erase");
    assert!(cfv.undo(), "undo the last stroke");
    assert!(cfv.len() < full);
    insides += prove(&cfv, &mut rng, "after undoing a stroke");
    cfv.clear();
    assert!(cfv.is_empty());
    assert_eq!(
        prove(&cfv, &mut rng, "after clear"),
        0,
        "nothing is inside nothing"
    );
    assert!(cfv.undo(), "undo the clear");
    insides += prove(&cfv, &mut rng, "after undoing the clear");
    // Saved and loaded: the same spheres, and a volume built from scratch.
    let dir = std::env::temp_dir().join(format!("rpar_cfv_edits_{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("tmp");
    let file = dir.join("cfv.json");
    cfv.save(&file).expect("save");
    let mut loaded = Cfv::load(&file).expect("load");
    assert_eq!(loaded.spheres(), cfv.spheres());
    insides += prove(&loaded, &mut rng, "after load");
    // Painting on past the loaded volume's field grows it.
    loaded
        .paint_stroke(&stroke([0.4, 0.0, 0.45], [0.4, 0.3, 0.6]), 0.08, &margins)
        .expect("a stroke");
    insides += prove(&loaded, &mut rng, "after painting on a loaded CFV");
    assert!(
        insides > 200,
        "the inside case must be exercised: {insides}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_plan_jobs_copy_keeps_its_volume_while_the_window_loads_another() {
    let mut rng = SplitMix64::new(34);
    let margins = Margins::default();
    let mut window = Cfv::new();
    window
        .paint_stroke(&stroke([0.0, 0.0, 0.1], [0.4, 0.0, 0.5]), 0.10, &margins)
        .expect("a stroke");
    // The job takes its copy (as the planner plugin does when it spawns a plan).
    let job = std::sync::Arc::new(window.clone());
    let held: Vec<Sphere> = job.spheres().to_vec();
    // The window loads a different volume.
    let other = Cfv::from_spheres(vec![Sphere {
        center: Vector3::new(0.0, 0.3, 0.3),
        radius: 0.05,
        stroke: 0,
    }]);
    let dir = std::env::temp_dir().join(format!("rpar_cfv_job_{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("tmp");
    let file = dir.join("other.ron");
    other.save(&file).expect("save");
    window = Cfv::load(&file).expect("load");
    assert_eq!(window.len(), 1);
    let checker = std::thread::spawn({
        let job = job.clone();
        move || {
            let mut rng = SplitMix64::new(35);
            prove(&job, &mut rng, "the job's copy")
        }
    });
    let insides = checker.join().expect("the job's thread");
    assert_eq!(
        job.spheres(),
        held.as_slice(),
        "the job's copy is unchanged"
    );
    assert!(insides > 30, "{insides}");
    prove(&window, &mut rng, "the loaded volume");
    let _ = std::fs::remove_dir_all(&dir);
}
