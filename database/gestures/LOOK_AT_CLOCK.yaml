name: LOOK_AT_CLOCK
description: "Look at the wrist clock (Table 3.2 #13)"
layer: gesture
source: authored keyframes
one_hand: true
parameters:
  speed: {default: 1.0, min: 0.5, max: 2.0}
channels: [shoulder_pitch_l, shoulder_roll_l, shoulder_yaw_l, elbow_l, forearm_twist_l, neck_yaw, neck_pitch]
keyframes:
  - {t_s: 0.0, pose: {}}
  - {t_s: 0.9, pose: {shoulder_pitch_l: 0.35, shoulder_yaw_l: 0.5, elbow_l: 0.4, forearm_twist_l: 0.8, neck_yaw: 0.3, neck_pitch: 0.35}}
  - {t_s: 2.0, pose: {shoulder_pitch_l: 0.35, shoulder_yaw_l: 0.5, elbow_l: 0.4, forearm_twist_l: 0.8, neck_yaw: 0.3, neck_pitch: 0.35}}
  - {t_s: 2.9, pose: {}}
key_pose: 1
