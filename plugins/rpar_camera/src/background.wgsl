// The camera image on the background quad: one texture read per pixel and nothing else. The
// standard material's unlit path still runs most of the PBR fragment shader, which on a CPU
// rasteriser cost about 0.1 s a frame for this one quad (BENCHMARKS.md, issue #19).
#import bevy_pbr::forward_io::VertexOutput

@group(#{MATERIAL_BIND_GROUP}) @binding(0) var image: texture_2d<f32>;
@group(#{MATERIAL_BIND_GROUP}) @binding(1) var image_sampler: sampler;

@fragment
fn fragment(in: VertexOutput) -> @location(0) vec4<f32> {
    return textureSample(image, image_sampler, in.uv);
}
