name: POINT_AT_MYSELF
description: "Point at myself (Table 3.2 #8)"
layer: gesture
source: authored keyframes
parameters:
  speed: {default: 1.0, min: 0.5, max: 2.0}
channels: [shoulder_pitch_r, shoulder_roll_r, shoulder_yaw_r, elbow_r, finger_curl_r, thumb_curl_r, neck_pitch]
keyframes:
  - {t_s: 0.0, pose: {}}
  - {t_s: 0.8, pose: {shoulder_pitch_r: 0.35, shoulder_roll_r: 0.05, shoulder_yaw_r: 0.6, elbow_r: 0.6, finger_curl_r: 0.9, thumb_curl_r: 0.8, neck_pitch: 0.1}}
  - {t_s: 1.6, pose: {shoulder_pitch_r: 0.35, shoulder_roll_r: 0.05, shoulder_yaw_r: 0.6, elbow_r: 0.6, finger_curl_r: 0.9, thumb_curl_r: 0.8, neck_pitch: 0.1}}
  - {t_s: 2.4, pose: {}}
key_pose: 1
