// rpar's lite shading for the CPU render path: one key light, a headlight and an ambient term,
// no PBR. On a CPU rasteriser the standard material's fragment shader cost about 250 ns a pixel
// even when unlit (BENCHMARKS.md, issue #19); this one costs a few.
#import bevy_pbr::{forward_io::VertexOutput, mesh_view_bindings::view}

@group(#{MATERIAL_BIND_GROUP}) @binding(0) var<uniform> color: vec4<f32>;

@fragment
fn fragment(in: VertexOutput, @builtin(front_facing) front: bool) -> @location(0) vec4<f32> {
#ifdef LITE_UNLIT
    return color;
#else
    var n = normalize(in.world_normal);
    if !front {
        n = -n;
    }
    let v = normalize(view.world_position - in.world_position.xyz);
    // The view's directional light sits at (1, -1.5, 3) looking at the base origin.
    let l = vec3<f32>(0.2673, -0.4009, 0.8018);
    let key = max(dot(n, l), 0.0);
    let head = max(dot(n, v), 0.0);
    let h = normalize(l + v);
    let spec = pow(max(dot(n, h), 0.0), 32.0) * 0.25;
    let shade = 0.35 + 0.45 * key + 0.3 * head;
    return vec4<f32>(color.rgb * shade + vec3<f32>(spec), color.a);
#endif
}
