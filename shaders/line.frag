#version 330 core
// Unlit: a path's colour is information, so shading must not change it.

in vec4 v_color;

out vec4 f_color;

void main() {
    f_color = v_color;
}
