# Actuator channel map: calibration and wire layout shared by the CAN and serial backends.
#
# Calibration: each channel's joint value q (rad, or unit stroke) maps linearly onto an
# actuator command (8-bit valve value):  raw = raw_lower + (q - lower) / (upper - lower) *
# (raw_upper - raw_lower), rounded and saturated to [0, 255]. raw_lower > raw_upper means the
# valve is plumbed inverted. Reading measured state inverts the same map. lower/upper are the
# robot description's limits for that channel.
#
# Wire order: the order of `channels` below is the byte order on both buses.
#
# CAN (classic CAN 2.0A, 11-bit ids, canbus.py):
#   setpoint_base_id + k   k = 0..5; data = raw values of wire channels 8k .. 8k+7 (last DLC 2)
#   sync_id                after the six setpoint frames; data = [seq]; the controller latches
#                          the whole 42-channel frame atomically on SYNC (CANopen-style)
#   hold_id                data = [0x01]: controller holds the current valve commands
#   feedback_base_id + k   from the controller: measured raw values, same grouping
#
# Serial (serial_port.py):
#   0xA5 0x5A | type | seq | len | payload[len] | crc16 (big-endian)
#   type 0x01 setpoints (len 42, wire order), 0x02 hold (len 0), 0x81 feedback (len 42)
#   crc16 = CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF) over type, seq, len and payload
version: 1
raw_bits: 8
can:
  setpoint_base_id: 0x100
  feedback_base_id: 0x180
  sync_id: 0x080
  hold_id: 0x081
  channels_per_frame: 8
serial:
  header: [0xA5, 0x5A]
  type_setpoint: 0x01
  type_hold: 0x02
  type_feedback: 0x81
channels:
  - {name: brow_l,              raw_lower:   0, raw_upper: 255}
  - {name: brow_r,              raw_lower:   0, raw_upper: 255}
  - {name: upper_lid_l,         raw_lower:   0, raw_upper: 255}
  - {name: upper_lid_r,         raw_lower:   0, raw_upper: 255}
  - {name: lower_lid_l,         raw_lower:   0, raw_upper: 255}
  - {name: lower_lid_r,         raw_lower:   0, raw_upper: 255}
  - {name: eye_yaw_l,           raw_lower:   0, raw_upper: 255}
  - {name: eye_yaw_r,           raw_lower:   0, raw_upper: 255}
  - {name: eye_pitch,           raw_lower:   0, raw_upper: 255}
  - {name: cheek_l,             raw_lower:   0, raw_upper: 255}
  - {name: cheek_r,             raw_lower:   0, raw_upper: 255}
  - {name: mouth_open,          raw_lower:   0, raw_upper: 255}
  - {name: mouth_corner,        raw_lower:   0, raw_upper: 255}
  - {name: neck_yaw,            raw_lower:   0, raw_upper: 255}
  - {name: neck_pitch,          raw_lower:   0, raw_upper: 255}
  - {name: neck_roll,           raw_lower:   0, raw_upper: 255}
  - {name: head_pitch,          raw_lower:   0, raw_upper: 255}
  - {name: torso_yaw,           raw_lower:   0, raw_upper: 255}
  - {name: torso_pitch,         raw_lower:   0, raw_upper: 255}
  - {name: torso_roll,          raw_lower:   0, raw_upper: 255}
  - {name: clavicle_raise_l,    raw_lower:   0, raw_upper: 255}
  - {name: clavicle_forward_l,  raw_lower:   0, raw_upper: 255}
  - {name: shoulder_pitch_l,    raw_lower:   0, raw_upper: 255}
  - {name: shoulder_roll_l,     raw_lower:   0, raw_upper: 255}
  - {name: shoulder_yaw_l,      raw_lower:   0, raw_upper: 255}
  - {name: elbow_l,             raw_lower:   0, raw_upper: 255}
  - {name: forearm_twist_l,     raw_lower:   0, raw_upper: 255}
  - {name: wrist_flex_l,        raw_lower:   0, raw_upper: 255}
  - {name: wrist_dev_l,         raw_lower:   0, raw_upper: 255}
  - {name: clavicle_raise_r,    raw_lower: 255, raw_upper:   0}
  - {name: clavicle_forward_r,  raw_lower: 255, raw_upper:   0}
  - {name: shoulder_pitch_r,    raw_lower: 255, raw_upper:   0}
  - {name: shoulder_roll_r,     raw_lower: 255, raw_upper:   0}
  - {name: shoulder_yaw_r,      raw_lower: 255, raw_upper:   0}
  - {name: elbow_r,             raw_lower: 255, raw_upper:   0}
  - {name: forearm_twist_r,     raw_lower: 255, raw_upper:   0}
  - {name: wrist_flex_r,        raw_lower: 255, raw_upper:   0}
  - {name: wrist_dev_r,         raw_lower: 255, raw_upper:   0}
  - {name: finger_curl_l,       raw_lower:   0, raw_upper: 255}
  - {name: thumb_curl_l,        raw_lower:   0, raw_upper: 255}
  - {name: finger_curl_r,       raw_lower: 255, raw_upper:   0}
  - {name: thumb_curl_r,        raw_lower: 255, raw_upper:   0}
