#version 330 core
// One texel per grid cell (NEAREST), optional thin cell borders of constant screen width.

uniform sampler2D u_texture;
uniform vec2 u_cells;          // (nx, ny)
uniform float u_border_px;     // border width in framebuffer pixels; 0 = none
uniform vec4 u_border_color;

in vec2 v_uv;

out vec4 f_color;

void main() {
    vec4 c = texture(u_texture, v_uv);
    if (u_border_px > 0.0) {
        vec2 cell = v_uv * u_cells;
        vec2 edge = min(fract(cell), 1.0 - fract(cell)) / max(fwidth(cell), vec2(1e-6));
        float line = 1.0 - smoothstep(u_border_px * 0.5 - 0.5, u_border_px * 0.5 + 0.5, min(edge.x, edge.y));
        float a = u_border_color.a * line;
        c = vec4(mix(c.rgb, u_border_color.rgb, a), max(c.a, a));
    }
    if (c.a <= 0.0) discard;
    f_color = c;
}
