#version 330 core
// Soft key light from over the viewer's shoulder + a sky/ground hemisphere ambient, lit in linear
// space and written gamma-encoded (the colour target is plain RGBA8, not sRGB).

uniform vec3 u_eye;          // camera position, world
uniform vec3 u_light_dir;    // unit vector towards the key light, world
uniform bool u_depth_only;   // a translucent mesh's depth pre-pass: write depth, blend in nothing
#ifdef CUT
uniform float u_cut_height;  // fragments of cut vertices above this z are discarded
in float v_cut;
#endif

in vec3 v_world;
in vec4 v_color;
#ifndef FLAT
in vec3 v_normal;
#endif

out vec4 f_color;

const vec3 SKY = vec3(0.68, 0.70, 0.74);
const vec3 GROUND = vec3(0.42, 0.40, 0.38);
const float KEY = 0.6;
const float WRAP = 0.25;  // wrap-around diffuse keeps the terminator soft
const float CAP = 0.62;   // section colour of cut walls, relative to their own colour
// A section face often lies in the floor's plane (a wall's bottom face seen from above): nudge it forward.
const float CAP_DEPTH_BIAS = 1.0e-5;

vec3 to_linear(vec3 c) { return pow(c, vec3(2.2)); }
vec3 to_display(vec3 c) { return pow(c, vec3(1.0 / 2.2)); }

vec4 shaded() {
#ifdef FLAT
    // The derivative cross product always points at the viewer, so it is two-sided for free.
    vec3 n = normalize(cross(dFdx(v_world), dFdy(v_world)));
#else
    vec3 n = normalize(v_normal);
    if (dot(n, u_eye - v_world) < 0.0) n = -n;  // light back faces as if they were front faces
#endif
    vec3 ambient = mix(GROUND, SKY, 0.5 + 0.5 * n.z);
    float diffuse = max((dot(n, u_light_dir) + WRAP) / (1.0 + WRAP), 0.0);
    vec3 rgb = to_linear(v_color.rgb) * (ambient + KEY * diffuse);
    rgb = rgb / (1.0 + 0.12 * rgb);  // gentle roll-off instead of a hard clip on bright faces
    return vec4(to_display(clamp(rgb, 0.0, 1.0)), v_color.a);
}

void main() {
    vec4 color;
#ifdef CUT
    bool cut = v_cut > 0.5 && u_cut_height < 1.0e30;
    if (cut && v_world.z > u_cut_height) discard;
    // Looking into a cut-open wall: paint its inside as a flat section colour, so walls read as solid
    // bands from above (assumes outward counter-clockwise winding, as trimesh writes it).
    bool cap = cut && !gl_FrontFacing;
    gl_FragDepth = cap ? gl_FragCoord.z - CAP_DEPTH_BIAS : gl_FragCoord.z;
    color = cap ? vec4(v_color.rgb * CAP, v_color.a) : shaded();
#else
    color = shaded();
#endif
    f_color = vec4(color.rgb, u_depth_only ? 0.0 : color.a);
}
