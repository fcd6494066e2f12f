name: BYEBYE
description: "Wave the left hand several times (Table 3.2 #9)"
layer: gesture
source: authored keyframes
parameters:
  repeats:   {default: 3, min: 1, max: 6, integer: true}
  amplitude: {default: 1.0, min: 0.5, max: 1.2}
  speed:     {default: 1.0, min: 0.5, max: 1.5}
channels: [shoulder_pitch_l, shoulder_roll_l, elbow_l, wrist_dev_l, forearm_twist_l, finger_curl_l]
keyframes:
  - {t_s: 0.0,  pose: {}}
  - {t_s: 0.7,  pose: {shoulder_pitch_l: 0.45, shoulder_roll_l: 0.7, elbow_l: 0.6, finger_curl_l: -0.3}}
  - {t_s: 0.95, pose: {shoulder_pitch_l: 0.45, shoulder_roll_l: 0.95, elbow_l: 0.5, wrist_dev_l: 0.3, finger_curl_l: -0.3}}
  - {t_s: 1.2,  pose: {shoulder_pitch_l: 0.45, shoulder_roll_l: 0.55, elbow_l: 0.7, wrist_dev_l: -0.3, finger_curl_l: -0.3}}
  - {t_s: 2.0,  pose: {}}
cycle: [2, 3]
key_pose: 1
