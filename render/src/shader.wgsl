// playtable's one shader (one pipeline per surface pattern; plain surfaces use `vs_plain` and
// `fs_plain`): Lambert shading per vertex with one directional light plus ambient, an
// optional procedural pattern per pixel (wood grain, floor checker),
// and linear view depth written as f32 bits to an R32Uint target so depth reads back on every
// backend (GL cannot copy depth textures).

struct Camera {
    view_proj: mat4x4<f32>,
    view: mat4x4<f32>,
    // xyz: unit direction toward the light (world), w: ambient share.
    light: vec4<f32>,
};

@group(0) @binding(0) var<uniform> cam: Camera;

// The surface pattern of everything one pipeline draws (0 plain, 1 wood, 2 checker): a
// pipeline-creation constant rather than a per-instance value, so the plain pipeline carries
// no pattern code at all. A software rasterizer runs every branch of a shader for all its
// lanes, and the wood grain's sines cost as much as the rest of the shading.
override PATTERN: u32 = 0u;

struct VertexIn {
    @location(0) position: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) m0: vec4<f32>,
    @location(3) m1: vec4<f32>,
    @location(4) m2: vec4<f32>,
    @location(5) m3: vec4<f32>,
    @location(6) n0: vec4<f32>,
    @location(7) n1: vec4<f32>,
    @location(8) n2: vec4<f32>,
    @location(9) color: vec4<f32>,
};

// Lambert shading is computed per vertex: most surfaces are flat (boxes), where it is the
// per-pixel value, and a software rasterizer pays per triangle and per pixel for every value
// it interpolates (the plain pipeline now interpolates four: the lit colour and the depth).
struct VertexOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) lit: vec3<f32>,
    @location(1) view_depth: f32,
    @location(2) world: vec3<f32>,
};

struct PlainOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) lit: vec3<f32>,
    @location(1) view_depth: f32,
};

// The item's colour under the light, at one vertex.
fn lit_color(v: VertexIn) -> vec3<f32> {
    let normal_m = mat3x3<f32>(v.n0.xyz, v.n1.xyz, v.n2.xyz);
    let n = normalize(normal_m * v.normal);
    let diffuse = max(dot(n, cam.light.xyz), 0.0);
    return v.color.rgb * (cam.light.w + (1.0 - cam.light.w) * diffuse);
}

// One vertex, placed and lit, with its world position for the patterns.
fn vertex(v: VertexIn) -> VertexOut {
    let model = mat4x4<f32>(v.m0, v.m1, v.m2, v.m3);
    let world = model * vec4<f32>(v.position, 1.0);
    var out: VertexOut;
    out.clip = cam.view_proj * world;
    out.lit = lit_color(v);
    out.view_depth = -(cam.view * world).z;
    out.world = world.xyz;
    return out;
}

@vertex
fn vs(v: VertexIn) -> VertexOut {
    return vertex(v);
}

// `vs` without the world position (the compiler drops its computation).
@vertex
fn vs_plain(v: VertexIn) -> PlainOut {
    let full = vertex(v);
    return PlainOut(full.clip, full.lit, full.view_depth);
}

struct FragmentOut {
    @location(0) color: vec4<f32>,
    @location(1) depth: u32,
};

// A sine's shape from two parabolas, sin(x) to within 0.056: a software rasterizer spends as
// long on one `sin` (range reduction and a polynomial, for every lane) as on the rest of the
// shading, and the wood grain on the desk, most of the static camera's pixels, needed four.
fn wave(x: f32) -> f32 {
    let u = fract(x * 0.15915494) - 0.5;
    return -16.0 * u * (0.5 - abs(u));
}

fn pattern_shade(kind: u32, p: vec3<f32>) -> f32 {
    if kind == 1u {
        // Wood: bands along x, bent by slow waves, with a fine grain.
        let bend = wave(p.y * 9.0 + p.z * 7.0) * 0.6 + wave(p.x * 2.3) * 1.5;
        let bands = 0.5 + 0.5 * wave(p.x * 45.0 + bend * 3.0);
        let grain = 0.5 + 0.5 * wave(p.x * 310.0 + bend * 20.0);
        return 0.86 + 0.12 * bands + 0.04 * grain;
    }
    if kind == 2u {
        // CALVIN's floor: a 0.5 m checker of (222, 222, 222) and white.
        let c = (i32(floor(p.x * 2.0)) + i32(floor(p.y * 2.0))) & 1;
        return select(1.0, 222.0 / 255.0, c == 0);
    }
    return 1.0;
}

@fragment
fn fs(in: VertexOut) -> FragmentOut {
    var out: FragmentOut;
    let c = in.lit * pattern_shade(PATTERN, in.world);
    out.color = vec4<f32>(clamp(c, vec3<f32>(0.0), vec3<f32>(1.0)), 1.0);
    out.depth = bitcast<u32>(in.view_depth);
    return out;
}

@fragment
fn fs_plain(in: PlainOut) -> FragmentOut {
    var out: FragmentOut;
    out.color = vec4<f32>(clamp(in.lit, vec3<f32>(0.0), vec3<f32>(1.0)), 1.0);
    out.depth = bitcast<u32>(in.view_depth);
    return out;
}
