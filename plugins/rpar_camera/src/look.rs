//! How 3D parts look, and the lite shading of the CPU render path.
//!
//! Plugins describe a part's look as a [`Look`]: a standard material. On the full path the view
//! draws it with that material. On the CPU path ([`ViewPath::cpu`]) it draws a [`LiteMaterial`]
//! made from it instead: the same colour, transparency, culling and unlit flag, shaded by one
//! key light and a headlight without PBR. The lite copies follow the standard material when it
//! changes, and parts that share a standard material share its lite copy, so they still batch.

use std::collections::HashMap;

use bevy::asset::AssetEvent;
use bevy::mesh::MeshVertexBufferLayoutRef;
use bevy::pbr::{MaterialPipeline, MaterialPipelineKey};
use bevy::prelude::*;
use bevy::render::render_resource::{
    AsBindGroup, Face, RenderPipelineDescriptor, SpecializedMeshPipelineError,
};
use bevy::shader::ShaderRef;

/// A 3D part's look, in standard-material terms (the view decides how it is drawn).
#[derive(Component, Clone, Debug, PartialEq, Eq, Deref)]
pub struct Look(pub Handle<StandardMaterial>);

/// The render path the view took at start-up.
#[derive(Resource, Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ViewPath {
    /// The CPU path: no multisampling, lite shading.
    pub cpu: bool,
}

impl ViewPath {
    /// The multisampling of the view's cameras on this path.
    pub fn msaa(self) -> Msaa {
        if self.cpu { Msaa::Off } else { Msaa::Sample4 }
    }
}

/// The lite material: a colour, shaded by one key light and a headlight (or unlit).
#[derive(Asset, TypePath, AsBindGroup, Clone, Debug, PartialEq)]
#[bind_group_data(LiteKey)]
pub struct LiteMaterial {
    /// Linear colour and alpha.
    #[uniform(0)]
    pub color: LinearRgba,
    /// How alpha is used.
    pub alpha_mode: AlphaMode,
    /// Back faces are culled.
    pub cull_back: bool,
    /// The colour as it is, unshaded.
    pub unlit: bool,
}

impl From<&StandardMaterial> for LiteMaterial {
    fn from(m: &StandardMaterial) -> Self {
        Self {
            color: m.base_color.to_linear(),
            alpha_mode: m.alpha_mode,
            cull_back: m.cull_mode == Some(Face::Back),
            unlit: m.unlit,
        }
    }
}

/// The pipeline key of a [`LiteMaterial`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct LiteKey {
    cull_back: bool,
    unlit: bool,
}

impl From<&LiteMaterial> for LiteKey {
    fn from(m: &LiteMaterial) -> Self {
        Self {
            cull_back: m.cull_back,
            unlit: m.unlit,
        }
    }
}

impl Material for LiteMaterial {
    fn fragment_shader() -> ShaderRef {
        "embedded://rpar_camera/lite.wgsl".into()
    }

    fn alpha_mode(&self) -> AlphaMode {
        self.alpha_mode
    }

    fn enable_prepass() -> bool {
        false
    }

    fn enable_shadows() -> bool {
        false
    }

    fn specialize(
        _pipeline: &MaterialPipeline,
        descriptor: &mut RenderPipelineDescriptor,
        _layout: &MeshVertexBufferLayoutRef,
        key: MaterialPipelineKey<Self>,
    ) -> Result<(), SpecializedMeshPipelineError> {
        descriptor.primitive.cull_mode = key.bind_group_data.cull_back.then_some(Face::Back);
        if key.bind_group_data.unlit
            && let Some(f) = descriptor.fragment.as_mut()
        {
            f.shader_defs.push("LITE_UNLIT".into());
        }
        Ok(())
    }
}

/// The lite copy of each standard material a [`Look`] has used.
#[derive(Resource, Default)]
pub(crate) struct LiteCopies(HashMap<AssetId<StandardMaterial>, Handle<LiteMaterial>>);

/// Gives each new or changed [`Look`] its material: the standard one on the full path, its lite
/// copy on the CPU path.
pub(crate) fn apply_looks(
    mut commands: Commands,
    path: Res<ViewPath>,
    looks: Query<(Entity, &Look), Changed<Look>>,
    standard: Res<Assets<StandardMaterial>>,
    mut lite: ResMut<Assets<LiteMaterial>>,
    mut copies: ResMut<LiteCopies>,
) {
    for (e, look) in &looks {
        if !path.cpu {
            commands.entity(e).insert(MeshMaterial3d(look.0.clone()));
            continue;
        }
        let id = look.0.id();
        let handle = match copies.0.get(&id) {
            Some(h) => h.clone(),
            None => {
                let Some(m) = standard.get(id) else {
                    warn!("a part's material is not loaded; it is drawn when it is");
                    continue;
                };
                let h = lite.add(LiteMaterial::from(m));
                copies.0.insert(id, h.clone());
                h
            }
        };
        commands.entity(e).insert(MeshMaterial3d(handle));
    }
}

/// Keeps the lite copies in step with their standard materials.
pub(crate) fn follow_standard(
    mut events: MessageReader<AssetEvent<StandardMaterial>>,
    standard: Res<Assets<StandardMaterial>>,
    mut lite: ResMut<Assets<LiteMaterial>>,
    mut copies: ResMut<LiteCopies>,
) {
    for ev in events.read() {
        match ev {
            AssetEvent::Modified { id } => {
                if let (Some(h), Some(m)) = (copies.0.get(id), standard.get(*id)) {
                    let new = LiteMaterial::from(m);
                    if lite.get(h).is_some_and(|old| *old != new)
                        && let Some(mut old) = lite.get_mut(h)
                    {
                        *old = new;
                    }
                }
            }
            AssetEvent::Removed { id } | AssetEvent::Unused { id } => {
                copies.0.remove(id);
            }
            _ => {}
        }
    }
}
