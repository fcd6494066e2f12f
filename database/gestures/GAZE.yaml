# Look toward (phi, theta): yaw left-positive, pitch up-positive (Table 3.2 #1, Fig. 4.12 range).
# Head and eyes share the gaze angle; the full head-eye model of appendix B comes with gaze.
name: GAZE
description: "Gaze at a speaker (Table 3.2 #1)"
layer: gaze
source: authored keyframes
hold_end: true
approach_s: 0.6          # min-jerk approach from wherever the head is when it starts
parameters:
  phi:   {default: 0.0, min: -1.0, max: 1.0}
  theta: {default: 0.0, min: -0.5, max: 0.5}
  speed: {default: 1.0, min: 0.5, max: 2.0}
channels: [neck_yaw, neck_pitch, eye_yaw_l, eye_yaw_r, eye_pitch]
keyframes:
  - {t_s: 0.0, pose: {neck_yaw: "0.75*phi", neck_pitch: "-0.75*theta", eye_yaw_l: "0.25*phi", eye_yaw_r: "0.25*phi", eye_pitch: "0.25*theta"}}
key_pose: 0
