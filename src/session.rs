//! The window session as a scene file: [`apply`] puts a scene's CFV, configurations,
//! demonstrations, curve settings, planned path and workflow step into the app (at start-up and
//! on load); saving writes the session back as a scene file with its sphere file, demonstrations
//! and planned path beside it, every file atomically, and reads the result back before saying
//! it is saved. Export writes the loaded path as CSV, JSON, RAPID and KRL.

use std::path::{Path, PathBuf};

use bevy::prelude::*;
use rpar_cfv::{Brush, CfvVolume};
use rpar_core::io::{format_csv, write_atomic};
use rpar_curves::{CurrentCurve, CurveSettings, Demonstrations, FollowRequest, LearnRequest};
use rpar_planner::{CurrentPlan, PlannedPath, PlannerSettings, Selection};
use rpar_robot::{JointState, Playback, Robot, SelectRobot, SetJoints, Trajectory};
use rpar_schedule::{AppSystems, Methodology, SessionCommand, SessionStatus, Step, Workflow};

use crate::scene::{
    CfvSpec, ConfigSpec, CurveSpec, DemoSource, FollowSpec, MethodologySpec, Scene, SessionSpec,
    TaskSpec,
};

/// The scene the window was opened with or last loaded.
#[derive(Resource, Debug, Clone)]
pub struct LoadedScene(pub Scene);

/// Applies the scene at start-up and carries out [`SessionCommand`]s. Needs the logic plugins
/// and the workflow plugin.
pub struct SessionPlugin;

impl Plugin for SessionPlugin {
    fn build(&self, app: &mut App) {
        app.add_systems(PostStartup, apply_loaded)
            .add_systems(Update, session_commands.in_set(AppSystems::Present));
    }
}

fn apply_loaded(world: &mut World) {
    if let Some(scene) = world.get_resource::<LoadedScene>().map(|s| s.0.clone()) {
        apply(world, &scene, false);
    }
}

fn session_commands(world: &mut World) {
    let commands: Vec<SessionCommand> = world
        .resource_mut::<Messages<SessionCommand>>()
        .drain()
        .collect();
    for c in commands {
        let result = match &c {
            SessionCommand::Save(p) => save(world, p),
            SessionCommand::Load(p) => match Scene::load(p) {
                Ok(scene) => {
                    apply(world, &scene, true);
                    let msg = format!("loaded {}", p.display());
                    world.insert_resource(LoadedScene(scene));
                    Ok(msg)
                }
                Err(e) => Err(e.to_string()),
            },
            SessionCommand::Export(dir) => export(world, dir),
        };
        world.resource_mut::<SessionStatus>().message = Some(result);
    }
}

/// The methodology a scene is for: its saved session's, else Class II when it has curves and
/// no tasks.
fn methodology_of(scene: &Scene) -> Methodology {
    match scene.file.session.as_ref().map(|s| s.methodology) {
        Some(MethodologySpec::ClassI) => Methodology::ClassI,
        Some(MethodologySpec::ClassII) => Methodology::ClassII,
        None if scene.tasks.is_empty() && !scene.curves.is_empty() => Methodology::ClassII,
        None => Methodology::ClassI,
    }
}

/// Puts `scene` into the app: the CFV and margins, the first task's configurations and
/// settings, the first curve's demonstrations, polyline, learner and follow settings, a saved
/// planned path, and the saved step. A saved Class II session past learning learns its curve
/// again (and follows it, if it was at the follow step): both are deterministic. On a `reload`
/// the robot is also put at the scene's joints (at start-up it already stands there, driven by
/// the probe).
pub fn apply(world: &mut World, scene: &Scene, reload: bool) {
    world.resource_mut::<CfvVolume>().0 = scene.cfv.clone();
    let session = scene.file.session.clone();
    {
        let mut brush = world.resource_mut::<Brush>();
        if let Some(m) = scene.file.cfv.as_ref().and_then(|c| c.margins) {
            brush.margins = m;
        }
        // The brush of the scene's last stroke, unless the session saved one.
        if let Some(r) = scene
            .file
            .cfv
            .as_ref()
            .and_then(|c| c.strokes.last())
            .and_then(|s| s.samples().ok())
            .map(|(_, r)| r)
        {
            brush.radius = r;
        }
        if let Some(r) = session.as_ref().and_then(|s| s.brush_radius) {
            brush.radius = r;
        }
    }
    let mut selection = Selection::default();
    if let Some((spec, qs)) = scene.tasks.first() {
        selection.start = qs.first().copied();
        selection.goal = qs.last().copied();
        selection.intermediates = qs[1..qs.len().saturating_sub(1)].to_vec();
        world.resource_mut::<PlannerSettings>().0 = spec.settings.clone();
    }
    world.insert_resource(selection);
    let mut demos = Demonstrations::default();
    let mut settings = world.resource::<CurveSettings>().clone();
    let mut orientation = None;
    let curve = scene.curves.first().cloned();
    if let Some((spec, ds, _)) = &curve {
        for d in ds {
            demos.push(d.points.clone());
        }
        demos.polyline = spec.polyline.iter().map(|p| (*p).into()).collect();
        settings.learn = spec.learner.clone().unwrap_or_default();
        if let Some(f) = &spec.follow {
            settings.spacing = f.spacing;
            settings.follow.speed = f.speed;
            settings.curve_t_tool = f.tool.map(|t| t.pose());
            orientation = Some(nalgebra::Vector3::from(f.start_tip));
        }
    }
    world.insert_resource(demos.clone());
    world.insert_resource(settings.clone());
    // The old plan and curve go.
    let old_plan = world.resource::<CurrentPlan>().0;
    let old_curve = world.resource::<CurrentCurve>().entity;
    for e in [old_plan, old_curve].into_iter().flatten() {
        if let Ok(ec) = world.get_entity_mut(e) {
            ec.despawn();
        }
    }
    world.insert_resource(Playback::default());
    let robot = world
        .query::<&Robot>()
        .iter(world)
        .next()
        .map(|r| r.model.clone());
    let mut plan = None;
    if let (Some((t, q)), Some(robot)) = (&scene.plan_path, &robot)
        && let Some(tr) = Trajectory::new("task", robot, t, q)
    {
        plan = Some(world.spawn((Name::new("plan (loaded)"), tr)).id());
    }
    world.insert_resource(CurrentPlan(plan));
    let methodology = methodology_of(scene);
    let step = session
        .as_ref()
        .and_then(|s| Step::from_key(&s.step))
        .unwrap_or(methodology.steps()[0]);
    let steps = methodology.steps();
    let at = |s: Step| steps.iter().position(|x| *x == s);
    let past = |s: Step| matches!((at(step), at(s)), (Some(a), Some(b)) if a > b);
    let mut current = CurrentCurve {
        entity: None,
        orientation,
    };
    if session.is_some() && methodology == Methodology::ClassII && past(Step::LearnCurve) {
        let mut e = world.spawn((
            Name::new("curve"),
            LearnRequest {
                name: "curve".into(),
                demos: demos.demos.clone(),
                polyline: (demos.polyline.len() >= 2).then(|| demos.polyline.clone()),
                settings: settings.learn.clone(),
            },
            rpar_curves::LearnHistory::default(),
        ));
        if step == Step::FollowCurve
            && let (Some(tip), Some(robot)) = (orientation, &robot)
        {
            e.insert(FollowRequest {
                probe_tip: tip,
                curve_t_tool: settings
                    .curve_t_tool
                    .unwrap_or_else(|| rpar_core::follow::default_curve_t_tool(robot)),
                spacing: settings.spacing,
                settings: settings.follow.clone(),
            });
        }
        current.entity = Some(e.id());
    }
    world.insert_resource(current);
    if reload {
        if robot.as_ref().is_some_and(|r| r.name != scene.robot.name) {
            world.write_message(SelectRobot(scene.robot.name.clone()));
        }
        world.write_message(SetJoints(scene.start));
    } else if scene.file.robot.start_deg.is_none()
        && let Some((_, qs)) = scene.tasks.first()
    {
        // A Class I scene opens with the robot at its task's start.
        world.write_message(SetJoints(qs[0]));
    }
    world.resource_mut::<Workflow>().methodology = methodology;
    world.resource_mut::<NextState<Step>>().set(step);
}

/// Saves the session as a scene file at `path`, with `STEM.cfv.json`, `STEM.demos.csv` and
/// `STEM.plan.csv` beside it; then reads it back.
pub fn save(world: &mut World, path: &Path) -> Result<String, String> {
    let Some(scene) = world.get_resource::<LoadedScene>().map(|s| s.0.clone()) else {
        return Err("no scene is loaded".into());
    };
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .map_or_else(|| PathBuf::from("."), Path::to_path_buf);
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .filter(|s| !s.is_empty())
        .ok_or_else(|| format!("{}: expected a file name like session.ron", path.display()))?;
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let mut file = scene.file.clone();
    let absolute = rpar_camera::config::absolute;
    file.markers = absolute(&scene.dir, &file.markers);
    file.robot_files = file
        .robot_files
        .iter()
        .map(|f| absolute(&scene.dir, f))
        .collect();
    file.camera = file.camera.rebased(&scene.dir);
    let (model, q) = world
        .query::<(&Robot, &JointState)>()
        .iter(world)
        .next()
        .map(|(r, j)| (r.model.clone(), j.q))
        .ok_or("there is no robot")?;
    if !scene.robots.iter().any(|r| r.name == file.robot.name) || model.name != scene.robot.name {
        file.robot.name = model.name.clone();
    }
    file.robot.start_deg = Some(q.iter().map(|v| v.to_degrees()).collect());
    let volume = &world.resource::<CfvVolume>().0;
    let brush = *world.resource::<Brush>();
    file.cfv = if volume.is_empty() {
        None
    } else {
        let name = format!("{stem}.cfv.json");
        volume.save(&dir.join(&name)).map_err(|e| e.to_string())?;
        Some(CfvSpec {
            files: vec![name],
            strokes: vec![],
            margins: Some(brush.margins),
        })
    };
    let selection = world.resource::<Selection>().clone();
    let deg =
        |q: &rpar_core::Joints| ConfigSpec::Joints(q.iter().map(|v| v.to_degrees()).collect());
    file.tasks = match selection.configurations() {
        Some(qs) => vec![TaskSpec {
            name: "task".into(),
            configurations: qs.iter().map(deg).collect(),
            settings: world.resource::<PlannerSettings>().0.clone(),
        }],
        None => vec![],
    };
    let demos = world.resource::<Demonstrations>().clone();
    let settings = world.resource::<CurveSettings>().clone();
    let current = *world.resource::<CurrentCurve>();
    file.curves = if demos.demos.is_empty() {
        vec![]
    } else {
        let name = format!("{stem}.demos.csv");
        let rows = demos.demos.iter().flat_map(|d| {
            d.points
                .iter()
                .map(move |p| vec![f64::from(d.id), p.x, p.y, p.z])
        });
        let csv = format_csv(&["demo", "x", "y", "z"], rows);
        let p = dir.join(&name);
        write_atomic(&p, csv.as_bytes()).map_err(|e| format!("{}: {e}", p.display()))?;
        vec![CurveSpec {
            name: "curve".into(),
            demos: DemoSource::File(name),
            polyline: demos.polyline.iter().map(|p| [p.x, p.y, p.z]).collect(),
            learner: Some(settings.learn.clone()),
            follow: current.orientation.map(|tip| FollowSpec {
                start_tip: [tip.x, tip.y, tip.z],
                tool: settings
                    .curve_t_tool
                    .map(|t| rpar_camera::config::PoseSpec::from_pose(&t)),
                spacing: settings.spacing,
                speed: settings.follow.speed,
            }),
        }]
    };
    let plan = world.resource::<CurrentPlan>().0;
    let plan_path = match plan.and_then(|e| world.get::<Trajectory>(e)) {
        Some(tr) => {
            let name = format!("{stem}.plan.csv");
            let p = dir.join(&name);
            write_atomic(&p, crate::export::path_csv(&tr.t, &tr.q).as_bytes())
                .map_err(|e| format!("{}: {e}", p.display()))?;
            Some(name)
        }
        None => None,
    };
    let methodology = match world.resource::<Workflow>().methodology {
        Methodology::ClassI => MethodologySpec::ClassI,
        Methodology::ClassII => MethodologySpec::ClassII,
    };
    file.expect = vec![];
    file.session = Some(SessionSpec {
        methodology,
        step: world.resource::<State<Step>>().get().key().to_string(),
        brush_radius: Some(brush.radius),
        plan_path,
    });
    let text = ron::ser::to_string_pretty(&file, ron::ser::PrettyConfig::default())
        .map_err(|e| format!("{}: {e}", path.display()))?;
    write_atomic(path, text.as_bytes()).map_err(|e| format!("{}: {e}", path.display()))?;
    Scene::load(path).map_err(|e| format!("saved, but it does not read back: {e}"))?;
    Ok(format!("saved {}", path.display()))
}

/// Writes the path being played (or else the current plan's or curve's) into `dir`.
pub fn export(world: &mut World, dir: &Path) -> Result<String, String> {
    let plan = world.resource::<CurrentPlan>().0;
    let curve = world.resource::<CurrentCurve>().entity;
    let source = world
        .resource::<Playback>()
        .source
        .or(plan.filter(|e| world.get::<Trajectory>(*e).is_some()))
        .or(curve.filter(|e| world.get::<Trajectory>(*e).is_some()))
        .ok_or("there is no path to export: plan or follow one first")?;
    let tr = world
        .get::<Trajectory>(source)
        .cloned()
        .ok_or("there is no path to export")?;
    let robot = world
        .query::<&Robot>()
        .iter(world)
        .next()
        .map(|r| r.model.clone())
        .ok_or("there is no robot")?;
    let (waypoints, times) = match world.get::<PlannedPath>(source) {
        Some(p) => (
            p.plan.waypoints.clone(),
            p.plan.timed.waypoint_times.clone(),
        ),
        None => (tr.q.clone(), tr.t.clone()),
    };
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let mut written = Vec::new();
    crate::export::write_path_files(
        dir,
        &crate::export::PathFiles {
            name: &tr.name,
            title: format!("{} — {}", tr.name, robot.title),
            robot: &robot,
            t: &tr.t,
            q: &tr.q,
            waypoints: &waypoints,
            times: &times,
            source: "rpar window session",
        },
        &mut written,
    )?;
    Ok(format!(
        "wrote {} into {}",
        written.join(", "),
        dir.display()
    ))
}
