# Xsens MVN Studio BVH export (23 segments, centimetres, Y up, facing +Z), the suit of Fig. 3.2.
name: xsens-mvn-bvh
unit_m: 0.01
axes: [x, y, z]
subsets:
  torso: [Hips, Chest, Chest2, Chest3, Chest4, Neck, Head]
  arm_l: [LeftShoulder, LeftElbow, LeftWrist, LeftWrist_end]
  arm_r: [RightShoulder, RightElbow, RightWrist, RightWrist_end]
end_effectors: [Head, LeftWrist_end, RightWrist_end]
registration:
  Hips: {robot: pelvis, weight: 1.0}
  Neck: {robot: neck, weight: 2.0}
  Head: {robot: head, weight: 1.0}
  LeftShoulder: {robot: shoulder_l, weight: 2.0}
  RightShoulder: {robot: shoulder_r, weight: 2.0}
retarget:
  pelvis: Hips
  neck: Neck
  head: Head_end
  shoulder_l: LeftShoulder
  elbow_l: LeftElbow
  wrist_l: LeftWrist
  shoulder_r: RightShoulder
  elbow_r: RightElbow
  wrist_r: RightWrist
