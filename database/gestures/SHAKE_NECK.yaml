name: SHAKE_NECK
description: "Shake the neck several times (Table 3.2 #5)"
layer: gesture
source: authored keyframes
parameters:
  repeats:   {default: 2, min: 1, max: 5, integer: true}
  amplitude: {default: 1.0, min: 0.3, max: 1.3}
  speed:     {default: 1.0, min: 0.5, max: 2.0}
channels: [neck_roll, neck_yaw]
keyframes:
  - {t_s: 0.0,  pose: {}}
  - {t_s: 0.35, pose: {neck_roll: 0.22, neck_yaw: 0.08}}
  - {t_s: 0.8,  pose: {neck_roll: -0.22, neck_yaw: -0.08}}
  - {t_s: 1.15, pose: {}}
cycle: [1, 2]
key_pose: 1
