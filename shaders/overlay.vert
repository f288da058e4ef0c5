#version 330 core
// A textured quad lying on a horizontal plane (grid heatmaps, painted masks).

uniform mat4 u_view;
uniform mat4 u_proj;

in vec3 in_position;
in vec2 in_uv;

out vec2 v_uv;

void main() {
    v_uv = in_uv;
    gl_Position = u_proj * u_view * vec4(in_position, 1.0);
}
