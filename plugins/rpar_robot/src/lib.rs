//! The robot plugin: a robot entity with one child per link frame, meshes generated from the DH
//! table, a [`JointState`], probe-driven IK through the core's teaching step, link transforms by
//! FK, and colours that show the state. Systems: probe → target in `AppSystems::Probe`, swap,
//! teach and FK in `AppSystems::Robot`, colours and the target gizmo in `AppSystems::Present`.
//!
//! | state | kind | written by |
//! | --- | --- | --- |
//! | [`RobotLibrary`] | resource | the app, from the scene, before start-up; this plugin on [`AddRobots`] |
//! | [`TeachConfig`] | resource | the app, from the scene, before start-up |
//! | [`RobotChoice`] | resource | the app, from the scene, before start-up; this plugin on [`SelectRobot`] and [`SetMount`] |
//! | [`ProbeTool`] | resource | the app inserts it; this plugin on [`DriveByProbe`] and [`SetProbeTool`] |
//! | [`Playback`] | resource | this plugin, on [`PlaybackCommand`]s |
//! | [`RobotRegistration`] | resource | this plugin, on [`RegisterCommand`]s (the robot's mount too) |
//! | [`Robot`], [`JointState`], [`ToolTarget`], [`RobotStatus`], [`VolumeCheck`], link entities | components | this plugin, on [`SelectRobot`], [`SetMount`], [`SetJoints`], [`Jog`], [`VolumeVerdict`] |
//! | [`Trajectory`] | component | the planner and curves plugins, on their result entities |

pub mod control;
pub mod mesh;
pub mod playback;
pub mod register;

pub use control::{Jog, JogFrame, SetJoints};
pub use playback::{Playback, PlaybackCommand, Trajectory};
pub use register::{RecordedPair, RecordedRegistration, RegisterCommand, RobotRegistration};

use bevy::prelude::*;
use nalgebra::{Translation3, UnitQuaternion, Vector3};
use rpar_camera::Look;
use rpar_core::pose::Pose;
use rpar_core::robot::{Joints, RobotModel};
use rpar_core::teach::{TeachSettings, TeachState, teach_step};
use rpar_core::validity::Invalid;
use rpar_markers::ProbeState;
use rpar_schedule::AppSystems;
use rpar_schedule::convert::transform_from_pose;

/// The robots the user can choose from.
#[derive(Resource, Debug, Clone)]
pub struct RobotLibrary {
    /// Built-ins and any loaded from files.
    pub robots: Vec<RobotModel>,
}

impl RobotLibrary {
    /// The built-in robots.
    pub fn builtins() -> Result<Self, rpar_core::RobotError> {
        rpar_core::robot::builtins().map(|robots| Self { robots })
    }

    /// The robot named `name`.
    pub fn get(&self, name: &str) -> Option<&RobotModel> {
        self.robots.iter().find(|r| r.name == name)
    }
}

/// Adds the markers and robot plugins to `app` with the built-in robot `name` at the base
/// (tests and tools that need a robot without a scene).
pub fn add_builtin_robot(app: &mut App, name: &str) -> Result<(), rpar_core::RobotError> {
    app.insert_resource(RobotLibrary::builtins()?)
        .insert_resource(RobotChoice {
            name: name.into(),
            mount: None,
            start: None,
        })
        .add_plugins((rpar_markers::MarkersPlugin, RobotPlugin));
    Ok(())
}

/// Which robot stands at the base, and where (`world_T_base`, overriding the robot file's).
#[derive(Resource, Debug, Clone)]
pub struct RobotChoice {
    /// Robot name in the library.
    pub name: String,
    /// Placement on marker B, if the scene sets one.
    pub mount: Option<Pose>,
    /// Starting joints (the robot's home if `None`).
    pub start: Option<Joints>,
}

/// Swap the robot at the base for another of the library.
#[derive(Message, Debug, Clone)]
pub struct SelectRobot(pub String);

/// A loaded scene's probe tool frame (`probe_T_tool`), from its marker map's tip or its own.
#[derive(Message, Debug, Clone, Copy, PartialEq)]
pub struct SetProbeTool(pub Pose);

/// A loaded scene's robots (built-ins and its robot files) join the library, replacing those of
/// the same name, so that the scene's robot can be selected.
#[derive(Message, Debug, Clone)]
pub struct AddRobots(pub Vec<RobotModel>);

/// Bolt the robot at this `world_T_base` (a loaded scene's mount, a placement chosen).
#[derive(Message, Debug, Clone, Copy, PartialEq)]
pub struct SetMount(pub Pose);

/// How the probe becomes a tool target: `base_T_tool = base_T_probe · probe_T_tool`.
#[derive(Resource, Debug, Clone, Copy)]
pub struct ProbeTool {
    /// The tool frame in the probe marker's frame.
    pub probe_t_tool: Pose,
    /// The probe drives the robot.
    pub drive: bool,
}

impl ProbeTool {
    /// The tool at the probe tip, its z axis pointing from the marker to the tip.
    pub fn at_tip(tip: &Vector3<f64>) -> Self {
        Self {
            probe_t_tool: Pose::from_parts(
                Translation3::from(*tip),
                UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
            ),
            drive: true,
        }
    }
}

/// Let the probe drive the robot, or not.
#[derive(Message, Debug, Clone, Copy, PartialEq, Eq)]
pub struct DriveByProbe(pub bool);

/// Teaching settings.
#[derive(Resource, Debug, Clone, Copy, Default)]
pub struct TeachConfig(pub TeachSettings);

/// A robot standing at the base.
#[derive(Component, Debug, Clone)]
#[require(
    Transform,
    Visibility,
    JointState,
    RobotStatus,
    ToolTarget,
    VolumeCheck
)]
pub struct Robot {
    /// Its model.
    pub model: RobotModel,
}

/// Joint angles (rad).
#[derive(Component, Debug, Clone, Copy, PartialEq, Default)]
pub struct JointState {
    /// `q1..qn`.
    pub q: Joints,
}

/// The tool pose the robot is asked to reach (`base_T_tool`), from the probe or a script.
#[derive(Component, Debug, Clone, Copy, PartialEq, Default)]
pub struct ToolTarget {
    /// The target; `None` holds the current joints.
    pub base_t_tool: Option<Pose>,
}

/// What the last teaching step did.
#[derive(Component, Debug, Clone, PartialEq)]
pub struct RobotStatus {
    /// The teaching state.
    pub state: TeachState,
}

impl Default for RobotStatus {
    fn default() -> Self {
        Self {
            state: TeachState::Tracking,
        }
    }
}

/// Whether the current configuration lies inside the CFV, as the last [`VolumeVerdict`] said:
/// `None` when not checked (no CFV), `Some(Ok)` inside, `Some(Err(why))` outside.
#[derive(Component, Debug, Clone, PartialEq, Default)]
pub struct VolumeCheck(pub Option<Result<(), Invalid>>);

/// The CFV plugin's verdict on a robot's current configuration; the robot plugin keeps it in
/// the robot's [`VolumeCheck`].
#[derive(Message, Debug, Clone, PartialEq)]
pub struct VolumeVerdict {
    /// The robot entity.
    pub robot: Entity,
    /// `None`: nothing to check against; else inside, or why not.
    pub verdict: Option<Result<(), Invalid>>,
}

/// The robot plugin's systems, each inside its `AppSystems` phase.
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RobotSystems {
    /// The probe pose into a tool target (in `AppSystems::Probe`).
    Target,
    /// Swapping, direct control, playback, teaching and FK (in `AppSystems::Robot`).
    Move,
    /// Volume verdicts, colours, the target gizmo and the trail (in `AppSystems::Present`).
    Present,
}

impl VolumeCheck {
    /// Checked and outside.
    pub fn outside(&self) -> bool {
        matches!(self.0, Some(Err(_)))
    }
}

/// The colour class of a robot state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum StateColor {
    /// On target.
    Valid,
    /// On target with a joint at its limit.
    AtLimit,
    /// Moving towards the target (damped or speed-limited).
    Approaching,
    /// The target is refused.
    Refused,
    /// On target but outside the CFV.
    OutsideCfv,
}

impl StateColor {
    /// The class of a teaching state.
    pub fn of(s: &TeachState) -> Self {
        match s {
            TeachState::Tracking => Self::Valid,
            TeachState::AtLimit { .. } => Self::AtLimit,
            TeachState::Approaching { .. } => Self::Approaching,
            TeachState::OutOfReach { .. } | TeachState::PastLimit { .. } => Self::Refused,
        }
    }

    /// The class of a teaching state with the CFV check: a reachable configuration outside the
    /// CFV shows as such.
    pub fn with_volume(s: &TeachState, v: &VolumeCheck) -> Self {
        match Self::of(s) {
            Self::Valid | Self::AtLimit if v.outside() => Self::OutsideCfv,
            c => c,
        }
    }

    /// Its colour.
    pub fn color(self) -> Color {
        match self {
            Self::Valid => Color::srgb(0.95, 0.48, 0.08),
            Self::AtLimit => Color::srgb(1.0, 0.86, 0.12),
            Self::Approaching => Color::srgb(0.62, 0.45, 0.95),
            Self::Refused => Color::srgb(0.92, 0.18, 0.12),
            Self::OutsideCfv => Color::srgb(0.85, 0.1, 0.75),
        }
    }
}

/// One frame of the chain: `0` the base, `1..=n` the links, `n + 1` the tool.
#[derive(Component, Debug, Clone, Copy)]
pub struct RobotLink {
    /// Frame index.
    pub frame: usize,
}

/// A visible piece of a link, recoloured by state: its own material (URDF colour) while the
/// robot is valid, the state's colour otherwise.
#[derive(Component, Debug, Clone)]
pub struct RobotPart {
    /// The part's own material, when the robot description gives it a colour.
    pub own: Option<Handle<StandardMaterial>>,
}

/// Materials by state class.
#[derive(Resource, Debug, Clone)]
pub struct RobotMaterials {
    /// Valid, at limit, approaching, refused, outside the CFV.
    pub by_state: [Handle<StandardMaterial>; 5],
    /// The end-effector cylinder (translucent).
    pub tool: Handle<StandardMaterial>,
}

impl RobotMaterials {
    fn for_state(&self, c: StateColor) -> Handle<StandardMaterial> {
        let i = match c {
            StateColor::Valid => 0,
            StateColor::AtLimit => 1,
            StateColor::Approaching => 2,
            StateColor::Refused => 3,
            StateColor::OutsideCfv => 4,
        };
        self.by_state[i].clone()
    }
}

/// The robot plugin.
pub struct RobotPlugin;

impl Plugin for RobotPlugin {
    fn build(&self, app: &mut App) {
        app.add_message::<SelectRobot>()
            .add_message::<SetMount>()
            .add_message::<AddRobots>()
            .add_message::<SetProbeTool>()
            .add_message::<SetJoints>()
            .add_message::<Jog>()
            .add_message::<PlaybackCommand>()
            .add_message::<VolumeVerdict>()
            .add_message::<DriveByProbe>()
            .add_message::<RegisterCommand>()
            .init_resource::<RobotRegistration>()
            .init_resource::<TeachConfig>()
            .init_resource::<Playback>()
            .configure_sets(
                Update,
                (
                    RobotSystems::Target.in_set(AppSystems::Probe),
                    RobotSystems::Move.in_set(AppSystems::Robot),
                    RobotSystems::Present.in_set(AppSystems::Present),
                ),
            )
            .add_systems(Startup, spawn_initial_robot)
            .add_systems(
                Update,
                (
                    probe_target.in_set(RobotSystems::Target),
                    (
                        add_robots,
                        select_robot,
                        set_mount,
                        register::registration,
                        control::direct_control,
                        playback::play,
                        teach,
                        fk_links,
                    )
                        .chain()
                        .in_set(RobotSystems::Move),
                    (
                        take_verdicts,
                        recolor.run_if(resource_exists::<RobotMaterials>),
                        finish_mesh_loads.run_if(
                            resource_exists::<RobotMaterials>
                                .and_then(resource_exists::<Assets<Mesh>>)
                                .and_then(resource_exists::<Assets<StandardMaterial>>),
                        ),
                    )
                        .chain()
                        .in_set(RobotSystems::Present),
                    (draw_target, playback::draw_trail)
                        .in_set(RobotSystems::Present)
                        .run_if(resource_exists::<GizmoConfigStore>),
                ),
            );
    }
}

/// Visual meshes of a robot being read from their files on the compute pool; the parts are added
/// under the links when the read is done.
#[derive(Component)]
pub struct MeshLoading(
    bevy::tasks::Task<
        Vec<(
            mesh::MeshRequest,
            Result<rpar_core::robot::collision::Triangles, rpar_core::robot::collision::MeshError>,
        )>,
    >,
);

/// One visible part under its link entity, with its own material when it has a colour.
fn spawn_part(
    commands: &mut Commands,
    link: Entity,
    part: &mesh::Part,
    meshes: &mut Assets<Mesh>,
    materials: &mut Assets<StandardMaterial>,
    mats: &RobotMaterials,
    state: StateColor,
) {
    let own = part.rgba.map(|c| {
        materials.add(StandardMaterial {
            base_color: Color::srgba(c[0], c[1], c[2], c[3]),
            perceptual_roughness: 0.6,
            metallic: 0.1,
            ..default()
        })
    });
    let material = match (part.tool, &own, state) {
        (true, _, _) => mats.tool.clone(),
        (false, Some(own), StateColor::Valid) => own.clone(),
        _ => mats.for_state(state),
    };
    let child = commands
        .spawn((
            RobotPart { own },
            Mesh3d(meshes.add(part.mesh.clone())),
            Look(material),
            part.transform,
        ))
        .id();
    commands.entity(link).add_child(child);
}

/// The robot bundle: a robot with its link frames; parts are added when assets exist, and the
/// mesh files are read on the compute pool.
fn spawn_robot(
    commands: &mut Commands,
    model: RobotModel,
    q: Joints,
    assets: Option<(
        &mut Assets<Mesh>,
        &mut Assets<StandardMaterial>,
        &RobotMaterials,
    )>,
) -> Entity {
    let frames = model.fk_frames(&q);
    let (geometry, requests) = if assets.is_some() {
        mesh::link_geometry(&model)
    } else {
        (Vec::new(), Vec::new())
    };
    for w in &model.warnings {
        warn!("robot {}: {w}", model.name);
    }
    let robot = commands
        .spawn((
            Name::new(format!("robot {}", model.name)),
            Robot {
                model: model.clone(),
            },
            JointState { q },
        ))
        .id();
    if !requests.is_empty() {
        let task = bevy::tasks::AsyncComputeTaskPool::get()
            .spawn(async move { mesh::read_meshes(requests) });
        commands.entity(robot).insert(MeshLoading(task));
    }
    let mut assets = assets;
    for frame in 0..=model.tool_frame() {
        let pose = frames.frame(frame);
        let link = commands
            .spawn((
                RobotLink { frame },
                transform_from_pose(&pose),
                Visibility::default(),
            ))
            .id();
        commands.entity(robot).add_child(link);
        if let Some((meshes, materials, mats)) = assets.as_mut() {
            for part in geometry.iter().filter(|p| p.frame == frame) {
                spawn_part(
                    commands,
                    link,
                    part,
                    meshes,
                    materials,
                    mats,
                    StateColor::Valid,
                );
            }
        }
    }
    robot
}

/// Adds the parts of mesh files read on the compute pool, coloured by the robot's state.
fn finish_mesh_loads(
    mut commands: Commands,
    mut robots: Query<(
        Entity,
        &mut Robot,
        &mut MeshLoading,
        &Children,
        &RobotStatus,
        &VolumeCheck,
    )>,
    links: Query<&RobotLink>,
    mut meshes: ResMut<Assets<Mesh>>,
    mut materials: ResMut<Assets<StandardMaterial>>,
    mats: Res<RobotMaterials>,
) {
    for (entity, mut robot, mut loading, children, status, volume) in &mut robots {
        let Some(read) = bevy::tasks::futures::check_ready(&mut loading.0) else {
            continue;
        };
        commands.entity(entity).remove::<MeshLoading>();
        let state = StateColor::with_volume(&status.state, volume);
        for (request, triangles) in &read {
            if let Err(e) = triangles {
                // In the log and, through the model's warnings, in the robot panel.
                let w = format!("{e}; drawn as a primitive");
                warn!("robot {}: {w}", robot.model.name);
                robot.model.warnings.push(w);
            }
            let part = mesh::mesh_part(request, triangles);
            let Some(link) = children
                .iter()
                .find(|c| links.get(*c).is_ok_and(|l| l.frame == part.frame))
            else {
                continue;
            };
            spawn_part(
                &mut commands,
                link,
                &part,
                &mut meshes,
                &mut materials,
                &mats,
                state,
            );
        }
    }
}

fn spawn_initial_robot(
    mut commands: Commands,
    library: Option<Res<RobotLibrary>>,
    choice: Option<Res<RobotChoice>>,
    meshes: Option<ResMut<Assets<Mesh>>>,
    materials: Option<ResMut<Assets<StandardMaterial>>>,
) {
    let (Some(library), Some(choice)) = (library, choice) else {
        return;
    };
    let Some(mut model) = library.get(&choice.name).cloned() else {
        error!("robot: '{}' is not in the library", choice.name);
        return;
    };
    if let Some(m) = choice.mount {
        model.mount = m;
    }
    let q = choice.start.unwrap_or(model.home);
    let mut materials = materials;
    let mats = match materials.as_mut() {
        Some(materials) => {
            let mk = |c: StateColor| StandardMaterial {
                base_color: c.color(),
                perceptual_roughness: 0.5,
                metallic: 0.2,
                ..default()
            };
            let m = RobotMaterials {
                by_state: [
                    StateColor::Valid,
                    StateColor::AtLimit,
                    StateColor::Approaching,
                    StateColor::Refused,
                    StateColor::OutsideCfv,
                ]
                .map(|c| materials.add(mk(c))),
                tool: materials.add(StandardMaterial {
                    base_color: Color::srgba(0.2, 0.7, 1.0, 0.45),
                    alpha_mode: AlphaMode::Blend,
                    ..default()
                }),
            };
            commands.insert_resource(m.clone());
            Some(m)
        }
        None => None,
    };
    match (meshes, materials, mats) {
        (Some(mut meshes), Some(mut materials), Some(mats)) => {
            spawn_robot(
                &mut commands,
                model,
                q,
                Some((&mut meshes, &mut materials, &mats)),
            );
        }
        _ => {
            spawn_robot(&mut commands, model, q, None);
        }
    }
}

/// Adds a loaded scene's robots to the library.
fn add_robots(mut requests: MessageReader<AddRobots>, library: Option<ResMut<RobotLibrary>>) {
    let Some(mut library) = library else {
        requests.clear();
        return;
    };
    for AddRobots(robots) in requests.read() {
        for r in robots {
            match library.robots.iter_mut().find(|x| x.name == r.name) {
                Some(slot) => *slot = r.clone(),
                None => library.robots.push(r.clone()),
            }
        }
    }
}

/// Moves the robot's base (after a swap in the same frame, so the new robot gets it).
fn set_mount(
    mut requests: MessageReader<SetMount>,
    mut robots: Query<(&mut Robot, &mut JointState)>,
    mut choice: Option<ResMut<RobotChoice>>,
) {
    let Some(SetMount(mount)) = requests.read().last().copied() else {
        return;
    };
    for (mut robot, mut joints) in &mut robots {
        if robot.model.mount != mount {
            robot.model.mount = mount;
            // The links follow the new base.
            joints.set_changed();
        }
    }
    if let Some(c) = choice.as_mut()
        && c.mount != Some(mount)
    {
        c.mount = Some(mount);
    }
}

/// Swaps the robot for another of the library at the same base.
fn select_robot(
    mut commands: Commands,
    mut requests: MessageReader<SelectRobot>,
    library: Option<Res<RobotLibrary>>,
    mut choice: Option<ResMut<RobotChoice>>,
    robots: Query<(Entity, &Robot, &ToolTarget)>,
    meshes: Option<ResMut<Assets<Mesh>>>,
    materials: Option<ResMut<Assets<StandardMaterial>>>,
    mats: Option<Res<RobotMaterials>>,
) {
    let Some(req) = requests.read().last().cloned() else {
        return;
    };
    let Some(library) = library else { return };
    let Some(mut model) = library.get(&req.0).cloned() else {
        warn!("robot: '{}' is not in the library", req.0);
        return;
    };
    let mut target = None;
    for (e, old, t) in &robots {
        if old.model.name == req.0 {
            return;
        }
        model.mount = old.model.mount;
        target = t.base_t_tool;
        commands.entity(e).despawn();
    }
    if let Some(c) = choice.as_mut() {
        c.name = req.0.clone();
    }
    let q = model.home;
    let e = match (meshes, materials, mats) {
        (Some(mut meshes), Some(mut materials), Some(mats)) => spawn_robot(
            &mut commands,
            model,
            q,
            Some((&mut meshes, &mut materials, &mats)),
        ),
        _ => spawn_robot(&mut commands, model, q, None),
    };
    commands.entity(e).insert(ToolTarget {
        base_t_tool: target,
    });
}

/// The probe's tool target, when the probe drives the robot.
fn probe_target(
    probe: Res<ProbeState>,
    tool: Option<ResMut<ProbeTool>>,
    mut drive: MessageReader<DriveByProbe>,
    mut frames: MessageReader<SetProbeTool>,
    mut robots: Query<&mut ToolTarget, With<Robot>>,
) {
    let Some(mut tool) = tool else {
        drive.clear();
        frames.clear();
        return;
    };
    for d in drive.read() {
        tool.drive = d.0;
    }
    if let Some(SetProbeTool(f)) = frames.read().last() {
        tool.probe_t_tool = *f;
    }
    if !tool.drive || !probe.is_changed() || !probe.live() {
        return;
    }
    let Some(base_t_probe) = probe.base_t_probe else {
        return;
    };
    let target = base_t_probe * tool.probe_t_tool;
    for mut t in &mut robots {
        t.base_t_tool = Some(target);
    }
}

/// One teaching step per frame towards the target.
fn teach(
    time: Res<Time>,
    config: Res<TeachConfig>,
    mut robots: Query<(&Robot, &ToolTarget, &mut JointState, &mut RobotStatus)>,
) {
    let dt = time.delta_secs_f64();
    for (robot, target, mut joints, mut status) in &mut robots {
        let Some(t) = target.base_t_tool else {
            continue;
        };
        let step = teach_step(&robot.model, &joints.q, &t, dt, &config.0);
        joints.set_if_neq(JointState { q: step.q });
        status.set_if_neq(RobotStatus { state: step.state });
    }
}

/// FK: link frames follow the joints.
fn fk_links(
    robots: Query<(&Robot, &JointState, &Children), Changed<JointState>>,
    mut links: Query<(&RobotLink, &mut Transform)>,
) {
    for (robot, joints, children) in &robots {
        let frames = robot.model.fk_frames(&joints.q);
        for child in children.iter() {
            if let Ok((link, mut tf)) = links.get_mut(child) {
                let pose = if link.frame == robot.model.tool_frame() {
                    frames.tool
                } else {
                    frames.links[link.frame]
                };
                *tf = transform_from_pose(&pose);
            }
        }
    }
}

/// Keeps the newest CFV verdict of each robot.
fn take_verdicts(mut verdicts: MessageReader<VolumeVerdict>, mut robots: Query<&mut VolumeCheck>) {
    for v in verdicts.read() {
        if let Ok(mut check) = robots.get_mut(v.robot) {
            check.set_if_neq(VolumeCheck(v.verdict.clone()));
        }
    }
}

/// Colours the robot by its state.
fn recolor(
    mats: Res<RobotMaterials>,
    robots: Query<
        (&RobotStatus, &VolumeCheck, &Children),
        Or<(Changed<RobotStatus>, Changed<VolumeCheck>)>,
    >,
    links: Query<&Children, With<RobotLink>>,
    mut parts: Query<(&mut Look, &RobotPart)>,
) {
    for (status, volume, children) in &robots {
        let state = StateColor::with_volume(&status.state, volume);
        let m = mats.for_state(state);
        for link in children.iter() {
            let Ok(link_children) = links.get(link) else {
                continue;
            };
            for part in link_children.iter() {
                if let Ok((mut mm, p)) = parts.get_mut(part)
                    && mm.0 != mats.tool
                {
                    mm.0 = match (&p.own, state) {
                        (Some(own), StateColor::Valid) => own.clone(),
                        _ => m.clone(),
                    };
                }
            }
        }
    }
}

/// The tool target as axes; a red cross through it when refused.
fn draw_target(mut gizmos: Gizmos, robots: Query<(&ToolTarget, &RobotStatus)>) {
    for (t, s) in &robots {
        let Some(p) = t.base_t_tool else { continue };
        let tf = transform_from_pose(&p);
        gizmos.axes(tf, 0.06);
        if s.state.refused() {
            let c = StateColor::Refused.color();
            let o = tf.translation;
            let d = 0.04;
            gizmos.line(o - Vec3::new(d, d, 0.0), o + Vec3::new(d, d, 0.0), c);
            gizmos.line(o - Vec3::new(d, -d, 0.0), o + Vec3::new(d, -d, 0.0), c);
            gizmos.sphere(Isometry3d::from_translation(o), 0.03, c);
        }
    }
}
