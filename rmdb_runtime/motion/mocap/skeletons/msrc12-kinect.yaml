# Kinect v1 SDK skeleton as recorded in MSRC-12 (20 joints, metres, camera frame: x toward
# the sensor's left, y up, z from the sensor toward the person). The person faces the sensor,
# so the subject frame is the camera frame turned half a turn about y.
name: msrc12-kinect
unit_m: 1.0
axes: [-x, y, -z]
columns: [HipCenter, Spine, ShoulderCenter, Head,
          ShoulderLeft, ElbowLeft, WristLeft, HandLeft,
          ShoulderRight, ElbowRight, WristRight, HandRight,
          HipLeft, KneeLeft, AnkleLeft, FootLeft,
          HipRight, KneeRight, AnkleRight, FootRight]
subsets:
  torso: [HipCenter, Spine, ShoulderCenter, Head]
  arm_l: [ShoulderLeft, ElbowLeft, WristLeft, HandLeft]
  arm_r: [ShoulderRight, ElbowRight, WristRight, HandRight]
end_effectors: [Head, HandLeft, HandRight]
registration:
  HipCenter: {robot: pelvis, weight: 1.0}
  ShoulderCenter: {robot: neck, weight: 2.0}
  Head: {robot: head, weight: 1.0}
  ShoulderLeft: {robot: shoulder_l, weight: 2.0}
  ShoulderRight: {robot: shoulder_r, weight: 2.0}
retarget:
  pelvis: HipCenter
  neck: ShoulderCenter
  head: Head
  shoulder_l: ShoulderLeft
  elbow_l: ElbowLeft
  wrist_l: WristLeft
  shoulder_r: ShoulderRight
  elbow_r: ElbowRight
  wrist_r: WristRight
