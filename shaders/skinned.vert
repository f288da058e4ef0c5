#version 330 core
// Linear blend skinning for shaders/mesh.frag (smooth variant): the mesh stays in its bind pose on the
// GPU and only the per-frame skinning matrices (joint world transform @ inverse bind) change. One mesh
// serves many bodies (app.render.renderables.SkinnedBody), so the colour is a uniform, not an attribute.
// NUM_JOINTS is defined by the loader (app.render.gl.load_program).

uniform mat4 u_view;
uniform mat4 u_proj;
uniform mat4 u_joints[NUM_JOINTS];
uniform vec4 u_color;

in vec3 in_position;  // bind pose, world
in vec3 in_normal;    // bind pose
in ivec4 in_joint_ids;
in vec4 in_weights;   // each vertex's weights sum to 1

out vec3 v_world;
out vec4 v_color;
out vec3 v_normal;

void main() {
    mat4 skin = in_weights.x * u_joints[in_joint_ids.x] + in_weights.y * u_joints[in_joint_ids.y]
              + in_weights.z * u_joints[in_joint_ids.z] + in_weights.w * u_joints[in_joint_ids.w];
    vec4 world = skin * vec4(in_position, 1.0);
    v_world = world.xyz;
    v_color = u_color;
    v_normal = mat3(skin) * in_normal;  // the blend of rotations is close to a rotation: no inverse-transpose
    gl_Position = u_proj * u_view * world;
}
