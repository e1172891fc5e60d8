//! The CFV plugin: the Collision-Free Volume ([`CfvVolume`], the core's `Cfv`) and one
//! [`CfvSphere`] entity per sphere, rebuilt in `AppSystems::Volume` whenever the volume changes,
//! drawn semi-transparent (§3.2) with one shared mesh and material so Bevy batches them.

use bevy::prelude::*;
use rpar_camera::convert::vec3;
use rpar_core::cfv::Cfv;
use rpar_schedule::AppSystems;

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
}

/// The CFV plugin.
pub struct CfvPlugin;

impl Plugin for CfvPlugin {
    fn build(&self, app: &mut App) {
        app.init_resource::<CfvVolume>()
            .add_systems(Startup, make_look)
            .add_systems(Update, sync_spheres.in_set(AppSystems::Volume));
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
    });
}

/// Rebuilds the sphere entities when the volume changes.
fn sync_spheres(
    mut commands: Commands,
    volume: Res<CfvVolume>,
    look: Option<Res<CfvLook>>,
    spheres: Query<Entity, With<CfvSphere>>,
) {
    if !volume.is_changed() {
        return;
    }
    for e in &spheres {
        commands.entity(e).despawn();
    }
    let batch: Vec<_> = volume
        .0
        .spheres()
        .iter()
        .enumerate()
        .map(|(index, s)| {
            (
                CfvSphere {
                    index,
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
                    .map(move |(s, t)| (s, t, Mesh3d(mesh.clone()), MeshMaterial3d(mat.clone()))),
            );
        }
        None => commands.spawn_batch(batch),
    }
}
