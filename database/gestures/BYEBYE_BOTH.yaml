name: BYEBYE_BOTH
description: "Wave both hands several times (Table 3.2 #10)"
layer: gesture
source: authored keyframes
parameters:
  repeats:   {default: 3, min: 1, max: 6, integer: true}
  amplitude: {default: 1.0, min: 0.5, max: 1.2}
  speed:     {default: 1.0, min: 0.5, max: 1.5}
channels: [shoulder_pitch_l, shoulder_roll_l, elbow_l, wrist_dev_l, finger_curl_l, shoulder_pitch_r, shoulder_roll_r, elbow_r, wrist_dev_r, finger_curl_r]
keyframes:
  - {t_s: 0.0,  pose: {}}
  - {t_s: 0.8,  pose: {shoulder_pitch_l: 0.45, shoulder_roll_l: 0.7, elbow_l: 0.6, finger_curl_l: -0.3, shoulder_pitch_r: 0.45, shoulder_roll_r: 0.7, elbow_r: 0.6, finger_curl_r: -0.3}}
  - {t_s: 1.05, pose: {shoulder_pitch_l: 0.45, shoulder_roll_l: 0.95, elbow_l: 0.5, wrist_dev_l: 0.3, finger_curl_l: -0.3, shoulder_pitch_r: 0.45, shoulder_roll_r: 0.95, elbow_r: 0.5, wrist_dev_r: 0.3, finger_curl_r: -0.3}}
  - {t_s: 1.3,  pose: {shoulder_pitch_l: 0.45, shoulder_roll_l: 0.55, elbow_l: 0.7, wrist_dev_l: -0.3, finger_curl_l: -0.3, shoulder_pitch_r: 0.45, shoulder_roll_r: 0.55, elbow_r: 0.7, wrist_dev_r: -0.3, finger_curl_r: -0.3}}
  - {t_s: 2.1,  pose: {}}
cycle: [2, 3]
key_pose: 1
