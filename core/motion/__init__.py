"""Stage 3 — motion completion between two anchors along a planned path (paper §3.4).

A Transformer CVAE in two parts, trained together: the PathRefiner turns the planned path (and the
scene around it) into a per-frame root trajectory, the MotionSynthesizer fills in the body pose of
every frame from that trajectory and tokens made of the start and end anchors. Both produce all
frames of a segment at once. Around them: the tensor encoding (`encoding`), the training recipe
(`training`), the public call that completes a segment in a scene (`complete`), the physical
clean-up (`postopt`), the FD feature encoder (`encoder`) and the paper's Table 3 (`evaluate`).
"""
