name: SWING
description: "Swing a hand (Table 3.2 #11)"
layer: gesture
source: authored keyframes
one_hand: true
parameters:
  repeats:   {default: 2, min: 1, max: 5, integer: true}
  amplitude: {default: 1.0, min: 0.5, max: 1.2}
  speed:     {default: 1.0, min: 0.5, max: 1.5}
channels: [shoulder_pitch_l, shoulder_roll_l, elbow_l, forearm_twist_l]
keyframes:
  - {t_s: 0.0, pose: {}}
  - {t_s: 0.5, pose: {shoulder_pitch_l: 0.6, shoulder_roll_l: 0.3, elbow_l: -0.6, forearm_twist_l: 0.5}}
  - {t_s: 1.0, pose: {shoulder_pitch_l: 0.1, shoulder_roll_l: 0.6, elbow_l: -0.7, forearm_twist_l: -0.3}}
  - {t_s: 1.5, pose: {}}
cycle: [1, 2]
key_pose: 1
