name: "NO"    # quoted: YAML reads a bare NO as false
description: "Shake the head (Table 3.2 #3)"
layer: gesture
source: authored keyframes
parameters:
  repeats:   {default: 2, min: 1, max: 5, integer: true}
  amplitude: {default: 1.0, min: 0.3, max: 1.5}
  speed:     {default: 1.0, min: 0.5, max: 2.0}
channels: [neck_yaw]
keyframes:
  - {t_s: 0.0,  pose: {}}
  - {t_s: 0.25, pose: {neck_yaw: 0.35}}
  - {t_s: 0.6,  pose: {neck_yaw: -0.35}}
  - {t_s: 0.85, pose: {}}
cycle: [1, 2]
key_pose: 1
