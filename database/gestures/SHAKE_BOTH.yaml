# Shake both arms quickly, hands l metres apart, looking toward (phi, theta) (Table 3.2 #15).
name: SHAKE_BOTH
description: "Shake both arms quickly (Table 3.2 #15)"
layer: gesture
source: authored keyframes
derive: breadth
database:            # examples measured by the distance between the hands
  measure: {hands_distance: [l]}
parameters:
  phi:     {default: 0.0, min: -1.0, max: 1.0}
  theta:   {default: 0.0, min: -0.5, max: 0.5}
  l:       {default: 0.5, min: 0.35, max: 1.2}
  repeats: {default: 4, min: 1, max: 8, integer: true}
  speed:   {default: 1.0, min: 0.5, max: 1.5}
channels: [shoulder_pitch_l, shoulder_roll_l, elbow_l, wrist_flex_l, shoulder_pitch_r, shoulder_roll_r, elbow_r, wrist_flex_r, neck_yaw, neck_pitch]
keyframes:
  - {t_s: 0.0,  pose: {}}
  - {t_s: 0.7,  pose: {shoulder_pitch_l: 1.1, shoulder_roll_l: d_roll, elbow_l: -0.9, shoulder_pitch_r: 1.1, shoulder_roll_r: d_roll, elbow_r: -0.9, neck_yaw: "0.8*phi", neck_pitch: "-0.8*theta"}}
  - {t_s: 0.88, pose: {shoulder_pitch_l: 1.2, shoulder_roll_l: d_roll, elbow_l: -1.0, wrist_flex_l: 0.4, shoulder_pitch_r: 1.2, shoulder_roll_r: d_roll, elbow_r: -1.0, wrist_flex_r: 0.4, neck_yaw: "0.8*phi", neck_pitch: "-0.8*theta"}}
  - {t_s: 1.06, pose: {shoulder_pitch_l: 1.0, shoulder_roll_l: d_roll, elbow_l: -0.8, wrist_flex_l: -0.4, shoulder_pitch_r: 1.0, shoulder_roll_r: d_roll, elbow_r: -0.8, wrist_flex_r: -0.4, neck_yaw: "0.8*phi", neck_pitch: "-0.8*theta"}}
  - {t_s: 1.8,  pose: {}}
cycle: [2, 3]
key_pose: 1
