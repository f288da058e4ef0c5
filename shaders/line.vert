#version 330 core
// Polylines as CPU-expanded ribbons (core profile has no reliable wide lines).

uniform mat4 u_view;
uniform mat4 u_proj;

in vec3 in_position;
in vec4 in_color;

out vec4 v_color;

void main() {
    v_color = in_color;
    gl_Position = u_proj * u_view * vec4(in_position, 1.0);
}
