name: SPREAD_BOTH
description: "Spread both arms widely (Table 3.2 #16)"
layer: gesture
source: authored keyframes
parameters:
  amplitude: {default: 1.0, min: 0.4, max: 1.0}
  speed:     {default: 1.0, min: 0.5, max: 2.0}
channels: [shoulder_pitch_l, shoulder_pitch_r, shoulder_roll_l, shoulder_roll_r, elbow_l, elbow_r, finger_curl_l, finger_curl_r]
keyframes:
  - {t_s: 0.0, pose: {}}
  - {t_s: 0.8, pose: {shoulder_pitch_l: 0.4, shoulder_pitch_r: 0.4, shoulder_roll_l: 1.2, shoulder_roll_r: 1.2, elbow_l: -1.0, elbow_r: -1.0, finger_curl_l: -0.3, finger_curl_r: -0.3}}
  - {t_s: 1.5, pose: {shoulder_pitch_l: 0.4, shoulder_pitch_r: 0.4, shoulder_roll_l: 1.2, shoulder_roll_r: 1.2, elbow_l: -1.0, elbow_r: -1.0, finger_curl_l: -0.3, finger_curl_r: -0.3}}
  - {t_s: 2.4, pose: {}}
key_pose: 1
