name: SHAKE
description: "Shake an arm quickly (Table 3.2 #14)"
layer: gesture
source: authored keyframes
one_hand: true
parameters:
  repeats:   {default: 4, min: 1, max: 8, integer: true}
  amplitude: {default: 1.0, min: 0.5, max: 1.2}
  speed:     {default: 1.0, min: 0.5, max: 1.5}
channels: [shoulder_pitch_l, shoulder_roll_l, elbow_l, wrist_flex_l, finger_curl_l]
keyframes:
  - {t_s: 0.0,  pose: {}}
  - {t_s: 0.6,  pose: {shoulder_pitch_l: 0.6, shoulder_roll_l: 0.3, elbow_l: -0.4, finger_curl_l: -0.2}}
  - {t_s: 0.78, pose: {shoulder_pitch_l: 0.7, shoulder_roll_l: 0.3, elbow_l: -0.6, wrist_flex_l: 0.4, finger_curl_l: -0.2}}
  - {t_s: 0.96, pose: {shoulder_pitch_l: 0.5, shoulder_roll_l: 0.3, elbow_l: -0.2, wrist_flex_l: -0.4, finger_curl_l: -0.2}}
  - {t_s: 1.6,  pose: {}}
cycle: [2, 3]
key_pose: 1
