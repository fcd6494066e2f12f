# Point at (x, y, z) with the hand on the target's side, looking at it (phi, theta).
name: POINT
description: "Point at something (Table 3.2 #18)"
layer: gesture
source: authored keyframes
one_hand: true
derive: point_at
database:            # the hand on a grid, measured by FK with where the face looks; IK at the key pose
  examples: hand_grid
  measure: {hand_l: [x, y, z], gaze: [face_phi, face_theta]}
  key_pose_correction: true
parameters:
  x:     {default: 0.5, min: -2.5, max: 2.5}
  y:     {default: 0.8, min: 0.0, max: 2.0}
  z:     {default: 1.5, min: 0.2, max: 4.0}
  phi:   {default: 0.0, min: -1.0, max: 1.0}
  theta: {default: 0.0, min: -0.5, max: 0.5}
  speed: {default: 1.0, min: 0.5, max: 2.0}
channels: [shoulder_pitch_l, shoulder_roll_l, shoulder_yaw_l, elbow_l, finger_curl_l, thumb_curl_l, neck_yaw, neck_pitch]
keyframes:
  - {t_s: 0.0, pose: {}}
  - {t_s: 0.8, pose: {shoulder_pitch_l: d_pitch, shoulder_roll_l: d_roll, elbow_l: d_elbow, finger_curl_l: 0.9, thumb_curl_l: 0.8, neck_yaw: "0.8*phi", neck_pitch: "-0.8*theta"}}
  - {t_s: 1.8, pose: {shoulder_pitch_l: d_pitch, shoulder_roll_l: d_roll, elbow_l: d_elbow, finger_curl_l: 0.9, thumb_curl_l: 0.8, neck_yaw: "0.8*phi", neck_pitch: "-0.8*theta"}}
  - {t_s: 2.8, pose: {}}
key_pose: 1
