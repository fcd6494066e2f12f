# Robot description of an Actroid-SIT-class seated android (thesis 3.2, Table 3.1).
#
# Frame (DESIGN.md): x lateral (+x is the robot's LEFT), y up, z forward out of the face,
# metres, origin at the pelvis. Joint values are radians; face channels other than the eyes
# are normalised actuator strokes in [0, 1] ("unit").
#
# channels: the 42 actuated channels, in frame order (face 13, neck 4, torso 3, arms 9 x 2,
#           hands 2 x 2). The executor's frame vector follows this order exactly.
# model:    the 26-DOF physical model (neck 2, torso 2, arms 9 x 2, hands 2 x 2) as a kinematic
#           tree of frames. A frame with `joint` rotates about `axis` (in the parent frame,
#           after the fixed `origin_m` translation) by that channel's value.
# links:    one collision capsule per link (segment a_m-b_m in a frame, radius_m).
# allowed_pairs: link pairs that touch by construction (adjacent links) and are never checked.
# markers:  a mocap-like marker set (Fig. 3.2) with torso / left-arm / right-arm subsets.
name: actroid-sit
version: 1

channels:
  # --- face (13): eyes in rad, the rest normalised strokes
  - {name: brow_l,          part: face,  unit: unit, lower: 0.0,  upper: 1.0,  velocity: 6.0, neutral: 0.5}
  - {name: brow_r,          part: face,  unit: unit, lower: 0.0,  upper: 1.0,  velocity: 6.0, neutral: 0.5}
  - {name: upper_lid_l,     part: face,  unit: unit, lower: 0.0,  upper: 1.0,  velocity: 10.0, neutral: 0.8}
  - {name: upper_lid_r,     part: face,  unit: unit, lower: 0.0,  upper: 1.0,  velocity: 10.0, neutral: 0.8}
  - {name: lower_lid_l,     part: face,  unit: unit, lower: 0.0,  upper: 1.0,  velocity: 6.0, neutral: 0.2}
  - {name: lower_lid_r,     part: face,  unit: unit, lower: 0.0,  upper: 1.0,  velocity: 6.0, neutral: 0.2}
  - {name: eye_yaw_l,       part: face,  unit: rad,  lower: -0.6, upper: 0.6,  velocity: 8.0, neutral: 0.0}
  - {name: eye_yaw_r,       part: face,  unit: rad,  lower: -0.6, upper: 0.6,  velocity: 8.0, neutral: 0.0}
  - {name: eye_pitch,       part: face,  unit: rad,  lower: -0.4, upper: 0.4,  velocity: 8.0, neutral: 0.0}
  - {name: cheek_l,         part: face,  unit: unit, lower: 0.0,  upper: 1.0,  velocity: 4.0, neutral: 0.2}
  - {name: cheek_r,         part: face,  unit: unit, lower: 0.0,  upper: 1.0,  velocity: 4.0, neutral: 0.2}
  - {name: mouth_open,      part: face,  unit: unit, lower: 0.0,  upper: 1.0,  velocity: 8.0, neutral: 0.0}
  - {name: mouth_corner,    part: face,  unit: unit, lower: 0.0,  upper: 1.0,  velocity: 4.0, neutral: 0.4}
  # --- neck (4)
  - {name: neck_yaw,        part: neck,  unit: rad,  lower: -1.2, upper: 1.2,  velocity: 3.0, neutral: 0.0}
  - {name: neck_pitch,      part: neck,  unit: rad,  lower: -0.5, upper: 0.6,  velocity: 3.0, neutral: 0.0}
  - {name: neck_roll,       part: neck,  unit: rad,  lower: -0.3, upper: 0.3,  velocity: 2.0, neutral: 0.0}
  - {name: head_pitch,      part: neck,  unit: rad,  lower: -0.3, upper: 0.3,  velocity: 2.0, neutral: 0.0}
  # --- torso (3)
  - {name: torso_yaw,       part: torso, unit: rad,  lower: -0.5, upper: 0.5,  velocity: 1.0, neutral: 0.0}
  - {name: torso_pitch,     part: torso, unit: rad,  lower: -0.2, upper: 0.6,  velocity: 1.0, neutral: 0.0}
  - {name: torso_roll,      part: torso, unit: rad,  lower: -0.2, upper: 0.2,  velocity: 0.8, neutral: 0.0}
  # --- left arm (9)
  - {name: clavicle_raise_l,   part: arm_l, unit: rad, lower: 0.0,  upper: 0.3, velocity: 1.5, neutral: 0.0}
  - {name: clavicle_forward_l, part: arm_l, unit: rad, lower: -0.1, upper: 0.3, velocity: 1.5, neutral: 0.0}
  - {name: shoulder_pitch_l,   part: arm_l, unit: rad, lower: -0.6, upper: 2.6, velocity: 3.0, neutral: 0.15}
  - {name: shoulder_roll_l,    part: arm_l, unit: rad, lower: -0.3, upper: 1.6, velocity: 3.0, neutral: 0.10}
  - {name: shoulder_yaw_l,     part: arm_l, unit: rad, lower: -1.2, upper: 1.2, velocity: 3.0, neutral: 0.0}
  - {name: elbow_l,            part: arm_l, unit: rad, lower: 0.0,  upper: 2.3, velocity: 4.0, neutral: 1.35}
  - {name: forearm_twist_l,    part: arm_l, unit: rad, lower: -1.4, upper: 1.4, velocity: 4.0, neutral: 0.0}
  - {name: wrist_flex_l,       part: arm_l, unit: rad, lower: -1.0, upper: 1.0, velocity: 5.0, neutral: 0.0}
  - {name: wrist_dev_l,        part: arm_l, unit: rad, lower: -0.4, upper: 0.4, velocity: 5.0, neutral: 0.0}
  # --- right arm (9)
  - {name: clavicle_raise_r,   part: arm_r, unit: rad, lower: 0.0,  upper: 0.3, velocity: 1.5, neutral: 0.0}
  - {name: clavicle_forward_r, part: arm_r, unit: rad, lower: -0.1, upper: 0.3, velocity: 1.5, neutral: 0.0}
  - {name: shoulder_pitch_r,   part: arm_r, unit: rad, lower: -0.6, upper: 2.6, velocity: 3.0, neutral: 0.15}
  - {name: shoulder_roll_r,    part: arm_r, unit: rad, lower: -0.3, upper: 1.6, velocity: 3.0, neutral: 0.10}
  - {name: shoulder_yaw_r,     part: arm_r, unit: rad, lower: -1.2, upper: 1.2, velocity: 3.0, neutral: 0.0}
  - {name: elbow_r,            part: arm_r, unit: rad, lower: 0.0,  upper: 2.3, velocity: 4.0, neutral: 1.35}
  - {name: forearm_twist_r,    part: arm_r, unit: rad, lower: -1.4, upper: 1.4, velocity: 4.0, neutral: 0.0}
  - {name: wrist_flex_r,       part: arm_r, unit: rad, lower: -1.0, upper: 1.0, velocity: 5.0, neutral: 0.0}
  - {name: wrist_dev_r,        part: arm_r, unit: rad, lower: -0.4, upper: 0.4, velocity: 5.0, neutral: 0.0}
  # --- hands (2 x 2)
  - {name: finger_curl_l,   part: hand_l, unit: rad, lower: 0.0, upper: 1.5, velocity: 6.0, neutral: 0.3}
  - {name: thumb_curl_l,    part: hand_l, unit: rad, lower: 0.0, upper: 1.2, velocity: 6.0, neutral: 0.2}
  - {name: finger_curl_r,   part: hand_r, unit: rad, lower: 0.0, upper: 1.5, velocity: 6.0, neutral: 0.3}
  - {name: thumb_curl_r,    part: hand_r, unit: rad, lower: 0.0, upper: 1.2, velocity: 6.0, neutral: 0.2}

# Human-like proportions of a seated adult (roughly 50th-percentile female, the Actroid-SIT's
# figure): shoulder breadth 0.40 m, upper arm 0.29 m, forearm 0.25 m, hand 0.18 m,
# seat-to-shoulder 0.52 m. Right-side axes are mirrored so a positive value means the same
# movement on both sides (raise, forward, abduct, flex, curl).
model:
  frames:
    - {name: pelvis}
    - {name: torso_yaw,   parent: pelvis,      origin_m: [0.0, 0.10, 0.0], joint: torso_yaw,   axis: [0, 1, 0]}
    - {name: torso_pitch, parent: torso_yaw,   origin_m: [0.0, 0.0, 0.0],  joint: torso_pitch, axis: [1, 0, 0]}
    - {name: chest,       parent: torso_pitch, origin_m: [0.0, 0.35, 0.0]}
    - {name: neck_yaw,    parent: chest,       origin_m: [0.0, 0.07, 0.0], joint: neck_yaw,    axis: [0, 1, 0]}
    - {name: neck_pitch,  parent: neck_yaw,    origin_m: [0.0, 0.03, 0.0], joint: neck_pitch,  axis: [1, 0, 0]}
    - {name: head,        parent: neck_pitch,  origin_m: [0.0, 0.10, 0.02]}
    # left arm
    - {name: clavicle_raise_l,   parent: chest,              origin_m: [0.02, 0.0, 0.0],  joint: clavicle_raise_l,   axis: [0, 0, 1]}
    - {name: clavicle_forward_l, parent: clavicle_raise_l,   origin_m: [0.0, 0.0, 0.0],   joint: clavicle_forward_l, axis: [0, -1, 0]}
    - {name: shoulder_pitch_l,   parent: clavicle_forward_l, origin_m: [0.18, 0.0, 0.0],  joint: shoulder_pitch_l,   axis: [-1, 0, 0]}
    - {name: shoulder_roll_l,    parent: shoulder_pitch_l,   origin_m: [0.0, 0.0, 0.0],   joint: shoulder_roll_l,    axis: [0, 0, 1]}
    - {name: shoulder_yaw_l,     parent: shoulder_roll_l,    origin_m: [0.0, 0.0, 0.0],   joint: shoulder_yaw_l,     axis: [0, -1, 0]}
    - {name: elbow_l,            parent: shoulder_yaw_l,     origin_m: [0.0, -0.29, 0.0], joint: elbow_l,            axis: [-1, 0, 0]}
    - {name: forearm_twist_l,    parent: elbow_l,            origin_m: [0.0, 0.0, 0.0],   joint: forearm_twist_l,    axis: [0, 1, 0]}
    - {name: wrist_flex_l,       parent: forearm_twist_l,    origin_m: [0.0, -0.25, 0.0], joint: wrist_flex_l,       axis: [0, 0, -1]}
    - {name: wrist_dev_l,        parent: wrist_flex_l,       origin_m: [0.0, 0.0, 0.0],   joint: wrist_dev_l,        axis: [-1, 0, 0]}
    - {name: finger_curl_l,      parent: wrist_dev_l,        origin_m: [0.0, -0.09, 0.0], joint: finger_curl_l,      axis: [0, 0, -1]}
    - {name: thumb_curl_l,       parent: wrist_dev_l,        origin_m: [-0.02, -0.03, 0.02], joint: thumb_curl_l,    axis: [0, 1, 0]}
    # right arm (mirror of the left in x)
    - {name: clavicle_raise_r,   parent: chest,              origin_m: [-0.02, 0.0, 0.0],  joint: clavicle_raise_r,   axis: [0, 0, -1]}
    - {name: clavicle_forward_r, parent: clavicle_raise_r,   origin_m: [0.0, 0.0, 0.0],    joint: clavicle_forward_r, axis: [0, 1, 0]}
    - {name: shoulder_pitch_r,   parent: clavicle_forward_r, origin_m: [-0.18, 0.0, 0.0],  joint: shoulder_pitch_r,   axis: [-1, 0, 0]}
    - {name: shoulder_roll_r,    parent: shoulder_pitch_r,   origin_m: [0.0, 0.0, 0.0],    joint: shoulder_roll_r,    axis: [0, 0, -1]}
    - {name: shoulder_yaw_r,     parent: shoulder_roll_r,    origin_m: [0.0, 0.0, 0.0],    joint: shoulder_yaw_r,     axis: [0, 1, 0]}
    - {name: elbow_r,            parent: shoulder_yaw_r,     origin_m: [0.0, -0.29, 0.0],  joint: elbow_r,            axis: [-1, 0, 0]}
    - {name: forearm_twist_r,    parent: elbow_r,            origin_m: [0.0, 0.0, 0.0],    joint: forearm_twist_r,    axis: [0, -1, 0]}
    - {name: wrist_flex_r,       parent: forearm_twist_r,    origin_m: [0.0, -0.25, 0.0],  joint: wrist_flex_r,       axis: [0, 0, 1]}
    - {name: wrist_dev_r,        parent: wrist_flex_r,       origin_m: [0.0, 0.0, 0.0],    joint: wrist_dev_r,        axis: [-1, 0, 0]}
    - {name: finger_curl_r,      parent: wrist_dev_r,        origin_m: [0.0, -0.09, 0.0],  joint: finger_curl_r,      axis: [0, 0, 1]}
    - {name: thumb_curl_r,       parent: wrist_dev_r,        origin_m: [0.02, -0.03, 0.02], joint: thumb_curl_r,      axis: [0, -1, 0]}

  links:
    # static: the seat-fixed pelvis and the thighs of a seated android
    - {name: pelvis,      frame: pelvis,      a_m: [0.11, 0.02, -0.02], b_m: [-0.11, 0.02, -0.02], radius_m: 0.10}
    - {name: thigh_l,     frame: pelvis,      a_m: [0.10, 0.0, 0.0],    b_m: [0.12, 0.0, 0.42],    radius_m: 0.075}
    - {name: thigh_r,     frame: pelvis,      a_m: [-0.10, 0.0, 0.0],   b_m: [-0.12, 0.0, 0.42],   radius_m: 0.075}
    - {name: torso,       frame: torso_pitch, a_m: [0.0, 0.02, 0.0],    b_m: [0.0, 0.30, 0.0],     radius_m: 0.125}
    - {name: neck,        frame: neck_yaw,    a_m: [0.0, -0.02, 0.0],   b_m: [0.0, 0.06, 0.0],     radius_m: 0.045}
    - {name: head,        frame: head,        a_m: [0.0, -0.01, 0.01],  b_m: [0.0, 0.05, 0.0],     radius_m: 0.09}
    - {name: clavicle_l,  frame: clavicle_forward_l, a_m: [0.0, 0.0, 0.0],  b_m: [0.16, 0.0, 0.0],  radius_m: 0.04}
    - {name: upper_arm_l, frame: shoulder_yaw_l,     a_m: [0.0, -0.02, 0.0], b_m: [0.0, -0.27, 0.0], radius_m: 0.045}
    - {name: forearm_l,   frame: forearm_twist_l,    a_m: [0.0, -0.03, 0.0], b_m: [0.0, -0.23, 0.0], radius_m: 0.038}
    - {name: palm_l,      frame: wrist_dev_l,        a_m: [0.0, -0.02, 0.0], b_m: [0.0, -0.08, 0.0], radius_m: 0.032}
    - {name: fingers_l,   frame: finger_curl_l,      a_m: [0.0, -0.01, 0.0], b_m: [0.0, -0.08, 0.0], radius_m: 0.022}
    - {name: thumb_l,     frame: thumb_curl_l,       a_m: [0.0, -0.01, 0.0], b_m: [0.0, -0.05, 0.0], radius_m: 0.015}
    - {name: clavicle_r,  frame: clavicle_forward_r, a_m: [0.0, 0.0, 0.0],  b_m: [-0.16, 0.0, 0.0], radius_m: 0.04}
    - {name: upper_arm_r, frame: shoulder_yaw_r,     a_m: [0.0, -0.02, 0.0], b_m: [0.0, -0.27, 0.0], radius_m: 0.045}
    - {name: forearm_r,   frame: forearm_twist_r,    a_m: [0.0, -0.03, 0.0], b_m: [0.0, -0.23, 0.0], radius_m: 0.038}
    - {name: palm_r,      frame: wrist_dev_r,        a_m: [0.0, -0.02, 0.0], b_m: [0.0, -0.08, 0.0], radius_m: 0.032}
    - {name: fingers_r,   frame: finger_curl_r,      a_m: [0.0, -0.01, 0.0], b_m: [0.0, -0.08, 0.0], radius_m: 0.022}
    - {name: thumb_r,     frame: thumb_curl_r,       a_m: [0.0, -0.01, 0.0], b_m: [0.0, -0.05, 0.0], radius_m: 0.015}

  allowed_pairs:
    - [pelvis, thigh_l]
    - [pelvis, thigh_r]
    - [thigh_l, thigh_r]
    - [pelvis, torso]
    - [torso, thigh_l]    # the trunk sits on the hips
    - [torso, thigh_r]
    - [torso, neck]
    - [neck, head]
    - [torso, clavicle_l]
    - [torso, clavicle_r]
    - [clavicle_l, clavicle_r]
    - [neck, clavicle_l]
    - [neck, clavicle_r]
    - [clavicle_l, upper_arm_l]
    - [clavicle_r, upper_arm_r]
    - [upper_arm_l, forearm_l]
    - [upper_arm_r, forearm_r]
    - [forearm_l, palm_l]
    - [forearm_r, palm_r]
    - [palm_l, fingers_l]
    - [palm_r, fingers_r]
    - [palm_l, thumb_l]
    - [palm_r, thumb_r]
    - [fingers_l, thumb_l]
    - [fingers_r, thumb_r]

  markers:
    - {name: pelvis,     frame: pelvis,          offset_m: [0.0, 0.0, 0.0]}
    - {name: chest,      frame: chest,           offset_m: [0.0, 0.0, 0.06]}
    - {name: neck,       frame: neck_yaw,        offset_m: [0.0, 0.0, 0.0]}
    - {name: head,       frame: head,            offset_m: [0.0, 0.0, 0.0]}
    - {name: eye_l,      frame: head,            offset_m: [0.032, 0.02, 0.085]}
    - {name: eye_r,      frame: head,            offset_m: [-0.032, 0.02, 0.085]}
    - {name: shoulder_l, frame: shoulder_pitch_l, offset_m: [0.0, 0.0, 0.0]}
    - {name: elbow_l,    frame: elbow_l,         offset_m: [0.0, 0.0, 0.0]}
    - {name: wrist_l,    frame: wrist_flex_l,    offset_m: [0.0, 0.0, 0.0]}
    - {name: hand_l,     frame: finger_curl_l,   offset_m: [0.0, -0.04, 0.0]}
    - {name: shoulder_r, frame: shoulder_pitch_r, offset_m: [0.0, 0.0, 0.0]}
    - {name: elbow_r,    frame: elbow_r,         offset_m: [0.0, 0.0, 0.0]}
    - {name: wrist_r,    frame: wrist_flex_r,    offset_m: [0.0, 0.0, 0.0]}
    - {name: hand_r,     frame: finger_curl_r,   offset_m: [0.0, -0.04, 0.0]}
  marker_subsets:   # Fig. 3.2: the body-part subsets the motion features use
    torso: [pelvis, chest, neck, head]
    arm_l: [shoulder_l, elbow_l, wrist_l, hand_l]
    arm_r: [shoulder_r, elbow_r, wrist_r, hand_r]
  end_effectors: [head, hand_l, hand_r]

# Poses used by tests and `rmdb robot check`: values are absolute, unlisted channels neutral.
example_poses:
  arms_raised:
    {shoulder_pitch_l: 2.4, shoulder_pitch_r: 2.4, elbow_l: 0.3, elbow_r: 0.3}
  point_forward_right:
    {shoulder_pitch_r: 1.5, elbow_r: 0.1, finger_curl_r: 1.2, neck_yaw: -0.4}
  bow:
    {torso_pitch: 0.5, neck_pitch: 0.3, elbow_l: 1.0, elbow_r: 1.0}
  spread_both:
    {shoulder_roll_l: 1.4, shoulder_roll_r: 1.4, elbow_l: 0.2, elbow_r: 0.2, finger_curl_l: 0.0, finger_curl_r: 0.0}
  wave_left:
    {shoulder_pitch_l: 0.6, shoulder_roll_l: 0.9, elbow_l: 2.0, wrist_dev_l: 0.3}
collision_poses:   # known self-collisions: the checker must report these
  forearms_crossed:
    {shoulder_pitch_l: 1.3, shoulder_pitch_r: 1.3, shoulder_roll_l: -0.3, shoulder_roll_r: -0.3,
     shoulder_yaw_l: 0.9, shoulder_yaw_r: 0.9, elbow_l: 1.3, elbow_r: 1.3}
  hand_in_chest:
    {shoulder_pitch_l: 0.6, shoulder_roll_l: -0.3, shoulder_yaw_l: 1.2, elbow_l: 2.3}
