//! The CFV plugin: the Collision-Free Volume ([`CfvVolume`], the core's `Cfv`), painted from the
//! probe sphere while the probe's paint action is on (Space in the paint step, or the panel's
//! latch), erased with a brush, undone stroke by stroke, cleared, saved, loaded and restored
//! ([`CfvCommand`]). One [`CfvSphere`] entity per sphere, drawn semi-transparent (§3.2) with one
//! shared mesh and material so Bevy batches them, and synced incrementally: painting a sphere
//! spawns one entity, it does not rebuild the rest. Once the volume settles, a job meshes the
//! union's boundary ([`rpar_core::cfv::union_surface`]) and the spheres it covers are hidden
//! behind that one translucent surface, so thousands of spheres cost one layer of fill, even on
//! a CPU renderer. The robot's current configuration is checked against the volume every time
//! either changes, and the verdict goes to the robot plugin ([`rpar_robot::VolumeVerdict`]), so
//! the user sees whether it reaches every part (§3.2, Fig. 8b).
//!
//! | state | kind | written by |
//! | --- | --- | --- |
//! | [`CfvVolume`], [`Brush`], [`CfvStatus`] | resources | this plugin ([`CfvSystems::Edit`]), on [`CfvCommand`]s and the probe |
//! | [`CfvSphere`] | components | this plugin |
//! | `rpar_robot::VolumeVerdict` | message | written here ([`CfvSystems::Check`]) |
//! | `rpar_schedule::Fact::Volume` | message | written here |

use std::path::PathBuf;

use bevy::prelude::*;
use rpar_camera::Look;
use rpar_core::cfv::{Cfv, CfvQuality, Margins, StrokeReport};
use rpar_core::validity::{CheckSettings, Validator};
use rpar_markers::{Erase, Paint, ProbeAction, ProbeState};
use rpar_robot::{JointState, Robot, VolumeVerdict};
use rpar_schedule::convert::vec3;
use rpar_schedule::{AppSystems, Fact, Job, Notice, Step};

/// The volume the robot must stay in.
#[derive(Resource, Debug, Clone, Default)]
pub struct CfvVolume(pub Cfv);

/// One sphere of the volume.
#[derive(Component, Debug, Clone, Copy)]
#[require(Transform, Visibility)]
pub struct CfvSphere {
    /// Index in the volume.
    pub index: usize,
    /// Radius `r0` (m).
    pub radius: f64,
}

/// The shared look of the spheres.
#[derive(Resource, Debug, Clone)]
pub struct CfvLook {
    /// A unit sphere.
    pub mesh: Handle<Mesh>,
    /// Translucent blue.
    pub material: Handle<StandardMaterial>,
    /// Translucent blue, both sides.
    pub surface_material: Handle<StandardMaterial>,
}

/// The entity drawing the union surface.
#[derive(Component, Debug, Clone, Copy)]
pub struct CfvSurface {
    /// Spheres it covers (the first this many).
    pub covers: usize,
}

/// The surface mesher: the volume's epoch (it changes whenever the spheres are rebuilt rather
/// than appended), and the running job.
#[derive(Resource, Default)]
struct Surfacing {
    epoch: u64,
    dirty: bool,
    job: Option<Job<(u64, usize, rpar_core::cfv::SurfaceMesh)>>,
}

/// The painting brush: the physical sphere on the probe, the margins of eq. (3), and the
/// eraser.
#[derive(Resource, Debug, Clone, Copy, PartialEq)]
pub struct Brush {
    /// Radius `r` of the physical sphere on the probe (m).
    pub radius: f64,
    /// Robot, tracking and modelling errors subtracted from `r` (eq. (3)).
    pub margins: Margins,
    /// Radius of the eraser ball (m).
    pub erase_radius: f64,
}

impl Default for Brush {
    fn default() -> Self {
        Self {
            radius: 0.06,
            margins: Margins::default(),
            erase_radius: 0.03,
        }
    }
}

impl Brush {
    /// `r0 = r − margins`, or why there is none.
    pub fn virtual_radius(&self) -> Result<f64, NothingLeft> {
        self.margins.virtual_radius(self.radius).ok_or(NothingLeft {
            margins: self.margins.total(),
            radius: self.radius,
        })
    }
}

/// The margins of eq. (3) leave nothing of the probe sphere.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error(
    "the margins ({:.1} mm) leave nothing of the {:.1} mm sphere",
    margins * 1e3,
    radius * 1e3
)]
pub struct NothingLeft {
    /// The margins' total (m).
    pub margins: f64,
    /// The sphere's radius r (m).
    pub radius: f64,
}

/// Edit, save or measure the volume.
#[derive(Message, Debug, Clone)]
pub enum CfvCommand {
    /// Undo the last stroke, erase or clear.
    Undo,
    /// Remove every sphere (undoable).
    Clear,
    /// Save to a sphere file (`.json`, `.csv` or `.ron`), atomically.
    Save(PathBuf),
    /// Replace the volume by a sphere file's.
    Load(PathBuf),
    /// Compute the quality numbers (union volume, fill, sphericity) in a job.
    Measure,
    /// Use this brush (radius, margins, eraser).
    SetBrush(Brush),
    /// Replace the volume and the brush (a scene or a saved session being opened).
    Restore {
        /// The new volume.
        cfv: Box<Cfv>,
        /// The brush it was painted with.
        brush: Brush,
    },
}

/// What the panel shows about the volume.
#[derive(Resource, Debug, Clone, Default)]
pub struct CfvStatus {
    /// The stroke being painted.
    pub stroke: Option<StrokeReport>,
    /// The last finished stroke.
    pub last_stroke: Option<StrokeReport>,
    /// The outcome of the last command (Ok: what was done; Err: what went wrong).
    pub message: Option<Notice>,
    /// The last quality numbers, and the sphere count they were measured at.
    pub quality: Option<(usize, CfvQuality)>,
    /// A quality job is running.
    pub measuring: bool,
}

/// A running quality measurement.
#[derive(Resource)]
struct QualityJob(Job<(usize, CfvQuality)>);

/// How far the sphere entities are in sync with the volume: the count and the last sphere.
#[derive(Resource, Debug, Default)]
struct Synced {
    count: usize,
    last: Option<(Vec3, f32)>,
}

/// The CFV plugin's systems, each inside its `AppSystems` phase.
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum CfvSystems {
    /// Painting, commands, sphere entities and the union surface (in `AppSystems::Volume`).
    Edit,
    /// The robot's configuration against the volume (in `AppSystems::Volume`, after `Edit`).
    Check,
    /// The brush gizmo (in `AppSystems::Present`).
    Present,
}

/// The CFV plugin.
pub struct CfvPlugin;

impl Plugin for CfvPlugin {
    fn build(&self, app: &mut App) {
        app.init_resource::<CfvVolume>()
            .init_resource::<Brush>()
            .init_resource::<CfvStatus>()
            .init_resource::<Synced>()
            .init_resource::<Surfacing>()
            .add_message::<CfvCommand>()
            .add_message::<Fact>()
            .configure_sets(
                Update,
                (
                    (CfvSystems::Edit, CfvSystems::Check)
                        .chain()
                        .in_set(AppSystems::Volume),
                    CfvSystems::Present.in_set(AppSystems::Present),
                ),
            )
            .add_systems(Startup, make_look)
            .add_systems(
                Update,
                (
                    (
                        commands,
                        paint,
                        poll_quality,
                        sync_spheres,
                        surface.run_if(resource_exists::<CfvLook>),
                    )
                        .chain()
                        .in_set(CfvSystems::Edit),
                    (check_robot, facts).chain().in_set(CfvSystems::Check),
                ),
            )
            .add_systems(
                Update,
                draw_brush
                    .in_set(CfvSystems::Present)
                    .run_if(in_state(Step::PaintCfv))
                    .run_if(resource_exists::<GizmoConfigStore>),
            );
    }
}

fn make_look(
    mut commands: Commands,
    meshes: Option<ResMut<Assets<Mesh>>>,
    materials: Option<ResMut<Assets<StandardMaterial>>>,
) {
    let (Some(mut meshes), Some(mut materials)) = (meshes, materials) else {
        return;
    };
    let surface_material = materials.add(StandardMaterial {
        base_color: Color::srgba(0.25, 0.55, 1.0, 0.2),
        alpha_mode: AlphaMode::Blend,
        cull_mode: None,
        double_sided: true,
        perceptual_roughness: 0.9,
        ..default()
    });
    commands.spawn((
        Name::new("CFV surface"),
        CfvSurface { covers: 0 },
        Look(surface_material.clone()),
        Transform::default(),
        Visibility::Hidden,
    ));
    commands.insert_resource(CfvLook {
        mesh: meshes.add(
            Sphere::new(1.0)
                .mesh()
                .ico(2)
                .unwrap_or_else(|_| Sphere::new(1.0).into()),
        ),
        material: materials.add(StandardMaterial {
            base_color: Color::srgba(0.25, 0.55, 1.0, 0.18),
            alpha_mode: AlphaMode::Blend,
            unlit: true,
            ..default()
        }),
        surface_material,
    });
}

/// One probe sample per frame into the open stroke while painting; the stroke closes (and
/// becomes one undo step) when painting stops.
fn paint(
    painting: Res<ProbeAction<Paint>>,
    erasing: Res<ProbeAction<Erase>>,
    probe: Res<ProbeState>,
    brush: Res<Brush>,
    mut volume: ResMut<CfvVolume>,
    mut status: ResMut<CfvStatus>,
) {
    let tip = probe.tip.filter(|_| probe.live());
    if painting.active
        && let Some(tip) = tip
    {
        match brush.virtual_radius() {
            Ok(r0) => {
                let added = volume.bypass_change_detection().0.paint_sample(tip, r0);
                if added {
                    volume.set_changed();
                }
                status.stroke = volume.0.open_stroke();
            }
            Err(e) => status.message = Some(Notice::Failed(e.to_string())),
        }
    } else if status.stroke.is_some() {
        status.last_stroke = volume.bypass_change_detection().0.end_stroke();
        status.stroke = None;
    }
    if erasing.active
        && let Some(tip) = tip
        && volume.0.erase(tip, brush.erase_radius) > 0
    {
        volume.set_changed();
    }
}

fn commands(
    mut requests: MessageReader<CfvCommand>,
    mut volume: ResMut<CfvVolume>,
    mut brush: ResMut<Brush>,
    mut status: ResMut<CfvStatus>,
    mut cmd: Commands,
) {
    for req in requests.read() {
        let message = match req {
            CfvCommand::Undo => {
                if volume.0.undo() {
                    Notice::Done(format!("undone: {} spheres left", volume.0.len()))
                } else {
                    Notice::failed("nothing to undo")
                }
            }
            CfvCommand::Clear => {
                volume.0.clear();
                Notice::done("cleared (undo brings it back)")
            }
            CfvCommand::Save(path) => match volume.0.save(path) {
                Ok(()) => Notice::Done(format!(
                    "saved {} spheres to {}",
                    volume.0.len(),
                    path.display()
                )),
                Err(e) => Notice::failed(e),
            },
            CfvCommand::Load(path) => match Cfv::load(path) {
                Ok(cfv) => {
                    let n = cfv.len();
                    volume.0 = cfv;
                    Notice::Done(format!("loaded {n} spheres from {}", path.display()))
                }
                Err(e) => Notice::failed(e),
            },
            CfvCommand::Measure => {
                let cfv = volume.0.clone();
                status.measuring = true;
                cmd.insert_resource(QualityJob(Job::spawn(move |_| {
                    (cfv.len(), cfv.quality(cfv.default_quality_edge()))
                })));
                continue;
            }
            CfvCommand::SetBrush(b) => {
                brush.set_if_neq(*b);
                continue;
            }
            CfvCommand::Restore { cfv, brush: b } => {
                volume.0 = (**cfv).clone();
                brush.set_if_neq(*b);
                status.stroke = None;
                status.quality = None;
                continue;
            }
        };
        status.message = Some(message);
    }
}

fn poll_quality(mut cmd: Commands, job: Option<ResMut<QualityJob>>, mut status: ResMut<CfvStatus>) {
    let Some(mut job) = job else { return };
    if let Some(q) = job.0.poll() {
        status.quality = Some(q);
        status.measuring = false;
        cmd.remove_resource::<QualityJob>();
    }
}

/// Brings the sphere entities in line with the volume: new spheres at the end are spawned
/// alone; any other change rebuilds them.
fn sync_spheres(
    mut commands: Commands,
    volume: Res<CfvVolume>,
    look: Option<Res<CfvLook>>,
    mut synced: ResMut<Synced>,
    mut surfacing: ResMut<Surfacing>,
    spheres: Query<Entity, With<CfvSphere>>,
    mut surfaces: Query<&mut Visibility, With<CfvSurface>>,
) {
    if !volume.is_changed() {
        return;
    }
    surfacing.dirty = true;
    let all = volume.0.spheres();
    let key = |s: &rpar_core::cfv::Sphere| (vec3(&s.center), s.radius as f32);
    let prefix_kept = synced.count <= all.len()
        && (synced.count == 0 || synced.last == Some(key(&all[synced.count - 1])));
    let from = if prefix_kept {
        synced.count
    } else {
        for e in &spheres {
            commands.entity(e).despawn();
        }
        // The surface shows spheres that may be gone: the spheres show until it is remade.
        surfacing.epoch += 1;
        for mut v in &mut surfaces {
            *v = Visibility::Hidden;
        }
        0
    };
    synced.count = all.len();
    synced.last = all.last().map(key);
    if from == all.len() {
        return;
    }
    let batch: Vec<_> = all[from..]
        .iter()
        .enumerate()
        .map(|(i, s)| {
            (
                CfvSphere {
                    index: from + i,
                    radius: s.radius,
                },
                Transform::from_translation(vec3(&s.center))
                    .with_scale(Vec3::splat(s.radius as f32)),
            )
        })
        .collect();
    match look {
        Some(look) => {
            let (mesh, mat) = (look.mesh.clone(), look.material.clone());
            commands.spawn_batch(
                batch
                    .into_iter()
                    .map(move |(s, t)| (s, t, Mesh3d(mesh.clone()), Look(mat.clone()))),
            );
        }
        None => commands.spawn_batch(batch),
    }
}

/// Meshes the union in a job when the volume has changed and no job runs; a finished mesh of
/// the current epoch replaces the surface and hides the spheres it covers.
fn surface(
    mut commands: Commands,
    volume: Res<CfvVolume>,
    mut surfacing: ResMut<Surfacing>,
    mut meshes: ResMut<Assets<Mesh>>,
    mut surfaces: Query<(Entity, &mut CfvSurface, &mut Visibility), Without<CfvSphere>>,
    mut spheres: Query<(&CfvSphere, &mut Visibility), Without<CfvSurface>>,
) {
    if let Some(job) = surfacing.job.as_mut()
        && let Some((epoch, count, mesh)) = job.poll()
    {
        surfacing.job = None;
        if epoch == surfacing.epoch {
            let n = mesh.positions.len();
            let handle = (n > 0).then(|| {
                meshes.add(
                    Mesh::new(
                        bevy::mesh::PrimitiveTopology::TriangleList,
                        bevy::asset::RenderAssetUsages::default(),
                    )
                    .with_inserted_attribute(Mesh::ATTRIBUTE_POSITION, mesh.positions)
                    .with_inserted_attribute(Mesh::ATTRIBUTE_NORMAL, mesh.normals),
                )
            });
            for (e, mut s, mut v) in &mut surfaces {
                s.covers = count;
                match &handle {
                    Some(h) => commands.entity(e).insert(Mesh3d(h.clone())),
                    None => commands.entity(e).remove::<Mesh3d>(),
                };
                v.set_if_neq(if n > 0 {
                    Visibility::Inherited
                } else {
                    Visibility::Hidden
                });
            }
            for (s, mut v) in &mut spheres {
                let want = if s.index < count && n > 0 {
                    Visibility::Hidden
                } else {
                    Visibility::Inherited
                };
                v.set_if_neq(want);
            }
        }
    }
    if surfacing.dirty && surfacing.job.is_none() {
        surfacing.dirty = false;
        let spheres = volume.0.spheres().to_vec();
        let epoch = surfacing.epoch;
        let cell = spheres
            .iter()
            .map(|s| s.radius)
            .fold(f64::INFINITY, f64::min)
            / 3.0;
        surfacing.job = Some(Job::spawn(move |_| {
            let n = spheres.len();
            (epoch, n, rpar_core::cfv::union_surface(&spheres, cell))
        }));
    }
}

/// Checks the robot's configuration against the volume whenever either changes.
fn check_robot(
    volume: Res<CfvVolume>,
    robots: Query<(Entity, Ref<Robot>, Ref<JointState>)>,
    mut out: MessageWriter<VolumeVerdict>,
) {
    for (entity, robot, joints) in &robots {
        if !(volume.is_changed() || robot.is_changed() || joints.is_changed()) {
            continue;
        }
        let verdict = if volume.0.is_empty() {
            None
        } else {
            let v = Validator::new(&robot.model, &volume.0, &[], CheckSettings::default());
            Some(v.check(&joints.q))
        };
        out.write(VolumeVerdict {
            robot: entity,
            verdict,
        });
    }
}

/// Tells the workflow how many spheres the volume has, when that changes.
fn facts(volume: Res<CfvVolume>, mut last: Local<Option<Fact>>, mut out: MessageWriter<Fact>) {
    let fact = Fact::Volume {
        spheres: volume.0.len(),
    };
    if *last != Some(fact) {
        *last = Some(fact);
        out.write(fact);
    }
}

/// The brush at the probe tip: the virtual sphere `r0` (solid when painting), the physical
/// sphere `r` faint, the eraser red when erasing.
fn draw_brush(
    mut gizmos: Gizmos,
    probe: Res<ProbeState>,
    brush: Res<Brush>,
    painting: Res<ProbeAction<Paint>>,
    erasing: Res<ProbeAction<Erase>>,
) {
    let Some(tip) = probe.tip.filter(|_| probe.live()) else {
        return;
    };
    let p = Isometry3d::from_translation(vec3(&tip));
    gizmos.sphere(p, brush.radius as f32, Color::srgba(1.0, 1.0, 1.0, 0.25));
    if let Ok(r0) = brush.virtual_radius() {
        let c = if painting.active {
            Color::srgb(0.3, 0.9, 1.0)
        } else {
            Color::srgba(0.3, 0.9, 1.0, 0.5)
        };
        gizmos.sphere(p, r0 as f32, c);
    }
    if erasing.active {
        gizmos.sphere(p, brush.erase_radius as f32, Color::srgb(1.0, 0.25, 0.2));
    }
}
