//! Robust to how the user paints: Figs. 14 and 15 painted again as a second user would paint
//! them (every stroke box's faces moved by up to 1.5 cm, its radius and sample step by up to
//! 1 cm, seeded), and each task planned by the default search. Its path is inside the
//! perturbed CFV by the dense check of every timed sample; where it finds none, it has searched
//! the whole ε lattice from the frontier (its completeness at that resolution), and RRT-Connect
//! finds none either.
//! `RPAR_PERTURBED_REPORT=FILE` writes each leg's planning time, for BENCHMARKS.md's
//! distribution.

use std::path::Path;

use rpar_core::job::JobControl;
use rpar_core::plan::{PlanError, PlannerChoice, TaskSettings, plan_task};
use rpar_core::rng::SplitMix64;
use rpar_core::validity::{CheckSettings, Validator};
use rpar_scene::{Scene, SceneFile, StrokeSpec};

/// Paintings of each figure.
const PAINTINGS: u64 = 10;

/// The scene file with its stroke boxes painted again by a second user, from `seed` (also the
/// grid's repaintings).
pub(crate) fn repainted(file: &SceneFile, seed: u64) -> SceneFile {
    let mut rng = SplitMix64::new(seed);
    let mut file = file.clone();
    let strokes = file.cfv.as_mut().map(|c| c.strokes.iter_mut());
    for s in strokes.into_iter().flatten() {
        if let StrokeSpec::Box {
            min,
            max,
            step,
            radius,
        } = s
        {
            for k in 0..3 {
                min[k] += rng.range(-0.015, 0.015);
                max[k] += rng.range(-0.015, 0.015);
                if max[k] < min[k] {
                    std::mem::swap(&mut min[k], &mut max[k]);
                }
            }
            *step = (*step + rng.range(-0.01, 0.01)).max(0.02);
            *radius += rng.range(-0.01, 0.01);
        }
    }
    file
}

#[test]
fn the_default_search_plans_wherever_rrt_connect_does_on_repainted_case_studies() {
    let (mut found, mut failed) = (0, 0);
    let mut times = Vec::new();
    for (figure, path) in [
        ("fig14", "scenes/pick_place_full.ron"),
        ("fig15", "scenes/pick_place_miniature.ron"),
    ] {
        let path = Path::new(path);
        let text = std::fs::read_to_string(path).expect("scene");
        let file: SceneFile = rpar_core::io::from_ron(&text, path, "a scene").expect("scene file");
        for seed in 0..PAINTINGS {
            let painted = repainted(&file, 1000 + seed);
            let text = ron::to_string(&painted).expect("ron");
            let scene = Scene::from_str(&text, path)
                .unwrap_or_else(|e| panic!("{figure} painting {seed}: {e}"));
            for (spec, qs) in &scene.tasks {
                let v = Validator::new(&scene.robot, &scene.cfv, &[], CheckSettings::default());
                let by_default =
                    plan_task(&scene.robot, &v, qs, &spec.settings, &JobControl::none());
                let name = format!("{figure} painting {seed} task {}", spec.name);
                match &by_default {
                    // Where the default search fails, the failure must be its proof: the search
                    // went on from the frontier until no lattice node was left, so no path on
                    // the ε lattice joins the configurations inside this CFV. RRT-Connect is run
                    // there too and must not find one either.
                    Err((leg, e)) => {
                        failed += 1;
                        assert!(
                            matches!(
                                **e,
                                PlanError::BeamExhausted {
                                    searched_all: true,
                                    ..
                                }
                            ),
                            "{name}: leg {leg} fails without exhausting the lattice: {e}"
                        );
                        let rrt = TaskSettings {
                            planner: PlannerChoice::RrtConnect,
                            ..spec.settings.clone()
                        };
                        let by_rrt = plan_task(&scene.robot, &v, qs, &rrt, &JobControl::none());
                        assert!(by_rrt.is_err(), "{name}: RRT-Connect plans, leg {leg}: {e}");
                    }
                    Ok(plan) => {
                        found += 1;
                        for q in &plan.timed.q {
                            assert!(v.check(q).is_ok(), "{name}: a sample leaves the CFV");
                        }
                        for leg in &plan.legs {
                            assert!(
                                leg.stats.search.starts_with("coarse") || leg.stats.coarse == 1
                            );
                            times.push(format!(
                                "{figure},{seed},{},{:.1},{}",
                                spec.name, leg.stats.planning_ms, leg.stats.coarse
                            ));
                        }
                    }
                }
            }
        }
    }
    assert!(
        found >= 2 * PAINTINGS as usize,
        "{found} tasks planned, {failed} not"
    );
    if let Ok(out) = std::env::var("RPAR_PERTURBED_REPORT") {
        let mut text = "figure,painting,task,planning_ms,coarse\n".to_string();
        text.push_str(&times.join("\n"));
        std::fs::write(out, text + "\n").expect("report");
    }
}
