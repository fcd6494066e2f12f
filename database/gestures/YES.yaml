# Authored keyframe gesture (interim library until the motion database of thesis 3.4 lands).
# Pose values are offsets from the neutral pose (rad); a string value names a parameter,
# optionally scaled: "phi", "-theta", "0.5*l".
name: "YES"   # quoted: YAML reads a bare YES as true
description: "Nod several times (Table 3.2 #2)"
layer: gesture
source: authored keyframes
parameters:
  repeats:   {default: 2, min: 1, max: 5, integer: true}
  amplitude: {default: 1.0, min: 0.3, max: 1.5}
  speed:     {default: 1.0, min: 0.5, max: 2.0}
channels: [neck_pitch, head_pitch]
keyframes:
  - {t_s: 0.0,  pose: {}}
  - {t_s: 0.25, pose: {neck_pitch: 0.28, head_pitch: 0.1}}
  - {t_s: 0.5,  pose: {neck_pitch: 0.02}}
  - {t_s: 0.8,  pose: {}}
cycle: [1, 2]
key_pose: 1
