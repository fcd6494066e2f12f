name: FLEX_MUSCLE
description: "Flex arm muscles (Table 3.2 #7)"
layer: gesture
source: authored keyframes
parameters:
  phi:   {default: 0.0, min: -1.0, max: 1.0}
  theta: {default: 0.0, min: -0.5, max: 0.5}
  speed: {default: 1.0, min: 0.5, max: 2.0}
channels: [shoulder_pitch_l, shoulder_roll_l, elbow_l, finger_curl_l, thumb_curl_l, shoulder_pitch_r, shoulder_roll_r, elbow_r, finger_curl_r, thumb_curl_r, neck_yaw, neck_pitch]
keyframes:
  - {t_s: 0.0, pose: {}}
  - {t_s: 0.9, pose: {shoulder_pitch_l: 0.2, shoulder_roll_l: 1.3, elbow_l: 0.6, finger_curl_l: 1.1, thumb_curl_l: 0.9, shoulder_pitch_r: 0.2, shoulder_roll_r: 1.3, elbow_r: 0.6, finger_curl_r: 1.1, thumb_curl_r: 0.9, neck_yaw: "0.8*phi", neck_pitch: "-0.8*theta"}}
  - {t_s: 1.8, pose: {shoulder_pitch_l: 0.2, shoulder_roll_l: 1.3, elbow_l: 0.7, finger_curl_l: 1.1, thumb_curl_l: 0.9, shoulder_pitch_r: 0.2, shoulder_roll_r: 1.3, elbow_r: 0.7, finger_curl_r: 1.1, thumb_curl_r: 0.9, neck_yaw: "0.8*phi", neck_pitch: "-0.8*theta"}}
  - {t_s: 2.8, pose: {}}
key_pose: 1
