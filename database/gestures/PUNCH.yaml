name: PUNCH
description: "Punch something (Table 3.2 #17)"
layer: gesture
source: authored keyframes
one_hand: true
derive: point_at
database:            # the hand on a grid, measured by FK; IK at the key pose
  examples: hand_grid
  measure: {hand_l: [x, y, z]}
  key_pose_correction: true
parameters:
  x:     {default: 0.2, min: -2.0, max: 2.0}
  y:     {default: 0.6, min: 0.0, max: 1.6}
  z:     {default: 1.0, min: 0.2, max: 3.0}
  speed: {default: 1.0, min: 0.5, max: 1.5}
channels: [shoulder_pitch_l, shoulder_roll_l, shoulder_yaw_l, elbow_l, finger_curl_l, thumb_curl_l]
keyframes:
  - {t_s: 0.0,  pose: {}}
  - {t_s: 0.6,  pose: {shoulder_pitch_l: 0.6, elbow_l: 0.6, finger_curl_l: 1.2, thumb_curl_l: 1.0}}
  - {t_s: 1.0,  pose: {shoulder_pitch_l: d_pitch, shoulder_roll_l: d_roll, elbow_l: d_elbow, finger_curl_l: 1.2, thumb_curl_l: 1.0}}
  - {t_s: 1.4,  pose: {shoulder_pitch_l: d_pitch, shoulder_roll_l: d_roll, elbow_l: d_elbow, finger_curl_l: 1.2, thumb_curl_l: 1.0}}
  - {t_s: 2.3,  pose: {}}
key_pose: 2
