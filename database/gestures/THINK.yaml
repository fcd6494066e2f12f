# Folding both arms, approximated collision-free: forearms stacked in front of the belly,
# the right one above the left (the capsules of a true fold would interpenetrate).
name: THINK
description: "Fold both arms (Table 3.2 #6)"
layer: gesture
source: authored keyframes
parameters:
  speed: {default: 1.0, min: 0.5, max: 2.0}
channels: [shoulder_pitch_l, shoulder_roll_l, shoulder_yaw_l, elbow_l, shoulder_pitch_r, shoulder_roll_r, shoulder_yaw_r, elbow_r, neck_pitch, neck_roll]
keyframes:
  - {t_s: 0.0, pose: {}}
  - {t_s: 1.0, pose: {shoulder_pitch_l: 0.43, shoulder_roll_l: -0.075, shoulder_yaw_l: 1.18, elbow_l: 0.09, shoulder_pitch_r: 0.69, shoulder_roll_r: -0.05, shoulder_yaw_r: 1.06, elbow_r: 0.47, neck_pitch: 0.15, neck_roll: 0.12}}
  - {t_s: 2.2, pose: {shoulder_pitch_l: 0.43, shoulder_roll_l: -0.075, shoulder_yaw_l: 1.18, elbow_l: 0.09, shoulder_pitch_r: 0.69, shoulder_roll_r: -0.05, shoulder_yaw_r: 1.06, elbow_r: 0.47, neck_pitch: 0.15, neck_roll: 0.12}}
  - {t_s: 3.2, pose: {}}
key_pose: 1
