# Look toward (phi, theta): yaw left-positive, pitch up-positive (Table 3.2 #1, Fig. 4.12 range).
# Appendix B shares the gaze between head and eyes (sharing rate eq. B.1, head angle B.3 with
# alpha) and converges both eyes on a point 1.5 m away (B.4-B.5); `derive: gaze` computes the
# channel offsets g_* from phi, theta and alpha.
name: GAZE
description: "Gaze at a speaker (Table 3.2 #1, appendix B)"
layer: gaze
source: authored keyframes
hold_end: true
approach_s: 0.6          # min-jerk approach from wherever the head is when it starts
derive: gaze
database:            # examples measured where the eyes look
  measure: {gaze: [phi, theta]}
parameters:
  phi:   {default: 0.0, min: -1.0, max: 1.0}
  theta: {default: 0.0, min: -0.5, max: 0.5}
  alpha: {default: 0.5, min: 0.0, max: 1.0}
  speed: {default: 1.0, min: 0.5, max: 2.0}
channels: [neck_yaw, neck_pitch, eye_yaw_l, eye_yaw_r, eye_pitch]
keyframes:
  - {t_s: 0.0, pose: {neck_yaw: "g_neck_yaw", neck_pitch: "g_neck_pitch", eye_yaw_l: "g_eye_yaw_l", eye_yaw_r: "g_eye_yaw_r", eye_pitch: "g_eye_pitch"}}
key_pose: 0
