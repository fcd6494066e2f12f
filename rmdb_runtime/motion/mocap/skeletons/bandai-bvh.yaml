# Bandai-Namco Research Motion Dataset BVH (27 joints, centimetres, Y up, facing +Z).
# Subsets as in Fig. 3.2; registration pairs put the capture onto the robot's markers (app. A).
name: bandai-bvh
unit_m: 0.01
axes: [x, y, z]          # subject frame (x left, y up, z forward) from the file's axes
subsets:
  torso: [Hips, Spine, Chest, Neck, Head]
  arm_l: [UpperArm_L, LowerArm_L, Hand_L, Hand_L_end]
  arm_r: [UpperArm_R, LowerArm_R, Hand_R, Hand_R_end]
end_effectors: [Head, Hand_L_end, Hand_R_end]
registration:
  Hips: {robot: pelvis, weight: 1.0}
  Neck: {robot: neck, weight: 2.0}
  Head: {robot: head, weight: 1.0}
  UpperArm_L: {robot: shoulder_l, weight: 2.0}
  UpperArm_R: {robot: shoulder_r, weight: 2.0}
retarget:                # robot marker -> capture marker (directions drive the robot's joints)
  pelvis: Hips
  neck: Neck
  head: Head_end
  shoulder_l: UpperArm_L
  elbow_l: LowerArm_L
  wrist_l: Hand_L
  shoulder_r: UpperArm_R
  elbow_r: LowerArm_R
  wrist_r: Hand_R
