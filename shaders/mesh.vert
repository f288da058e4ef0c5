#version 330 core
// Triangle meshes. FLAT: shade per face from screen-space derivatives instead of vertex normals.
// CUT: a per-vertex flag marks geometry (walls) that may be cut away above a height.

uniform mat4 u_view;
uniform mat4 u_proj;

in vec3 in_position;
in vec4 in_color;
#ifndef FLAT
in vec3 in_normal;
out vec3 v_normal;
#endif
#ifdef CUT
in float in_cut;
out float v_cut;
#endif

out vec3 v_world;
out vec4 v_color;

void main() {
    v_world = in_position;
    v_color = in_color;
#ifndef FLAT
    v_normal = in_normal;
#endif
#ifdef CUT
    v_cut = in_cut;
#endif
    gl_Position = u_proj * u_view * vec4(in_position, 1.0);
}
