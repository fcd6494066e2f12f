attribution: 'Captured gestures are derived from the Bandai-Namco-Research-Motiondataset
  (Kobayashi et al. 2023), CC BY-NC 4.0: non-commercial use only, with attribution.'
gestures:
  BOW:
    data: 'Captured gestures are derived from the Bandai-Namco-Research-Motiondataset
      (Kobayashi et al. 2023), CC BY-NC 4.0: non-commercial use only, with attribution.'
    examples: 10
    found_spans_with_the_label: 7/10
    labelled_clips_used: 0
    reference: dataset-1_bow_active_001.bvh
    source: captures
  BYEBYE:
    examples: 10
    file: database/gestures/BYEBYE.yaml
    source: authored keyframes
    varied:
    - amplitude
    - speed
  BYEBYE_BOTH:
    data: 'Captured gestures are derived from the Bandai-Namco-Research-Motiondataset
      (Kobayashi et al. 2023), CC BY-NC 4.0: non-commercial use only, with attribution.'
    examples: 12
    found_spans_with_the_label: 12/12
    labelled_clips_used: 0
    reference: dataset-2_wave-both-hands_normal_001.bvh
    source: captures
  FLEX_MUSCLE:
    examples: 16
    file: database/gestures/FLEX_MUSCLE.yaml
    source: authored keyframes
    varied:
    - phi
    - theta
  GAZE:
    examples: 16
    file: database/gestures/GAZE.yaml
    source: authored keyframes
    varied:
    - phi
    - theta
  LOOK_AT_CLOCK:
    examples: 10
    file: database/gestures/LOOK_AT_CLOCK.yaml
    source: authored keyframes
    varied:
    - speed
    - side
  'NO':
    examples: 10
    file: database/gestures/NO.yaml
    source: authored keyframes
    varied:
    - amplitude
    - speed
  POINT:
    examples: 16
    file: database/gestures/POINT.yaml
    rejected_examples:
    - 'POINT.yaml x=-1.133, y=0.000, z=1.333, phi=-0.343, theta=-0.500, side=1.000:
      self-collides'
    - 'POINT.yaml x=-0.095, y=0.000, z=1.769, phi=0.492, theta=-0.500, side=1.000:
      self-collides'
    source: authored keyframes
    varied:
    - x
    - y
    - z
    - phi
    - theta
    - side
  POINT_AT_MYSELF:
    examples: 10
    file: database/gestures/POINT_AT_MYSELF.yaml
    source: authored keyframes
    varied:
    - speed
  PUNCH:
    examples: 16
    file: database/gestures/PUNCH.yaml
    rejected_examples:
    - 'PUNCH.yaml x=-1.133, y=0.000, z=1.333, side=1.000: self-collides'
    - 'PUNCH.yaml x=-0.095, y=0.000, z=1.769, side=1.000: self-collides'
    source: authored keyframes
    varied:
    - x
    - y
    - z
    - side
  SHAKE:
    examples: 10
    file: database/gestures/SHAKE.yaml
    source: authored keyframes
    varied:
    - amplitude
    - speed
    - side
  SHAKE_BOTH:
    examples: 27
    file: database/gestures/SHAKE_BOTH.yaml
    source: authored keyframes
    varied:
    - phi
    - theta
    - l
  SHAKE_NECK:
    examples: 10
    file: database/gestures/SHAKE_NECK.yaml
    source: authored keyframes
    varied:
    - amplitude
    - speed
  SPREAD_BOTH:
    examples: 10
    file: database/gestures/SPREAD_BOTH.yaml
    source: authored keyframes
    varied:
    - amplitude
    - speed
  SWING:
    examples: 10
    file: database/gestures/SWING.yaml
    source: authored keyframes
    varied:
    - amplitude
    - speed
    - side
  SWING_BOTH:
    examples: 10
    file: database/gestures/SWING_BOTH.yaml
    source: authored keyframes
    varied:
    - amplitude
    - speed
  THINK:
    examples: 10
    file: database/gestures/THINK.yaml
    source: authored keyframes
    varied:
    - speed
  'YES':
    examples: 10
    file: database/gestures/YES.yaml
    source: authored keyframes
    varied:
    - amplitude
    - speed
rejected_spans:
- error_m: 0.0
  gesture: BOW
  self_collides: true
  span: dataset-1_bow_happy_001.bvh@0.60-4.37s
- error_m: 0.0
  gesture: BOW
  self_collides: true
  span: dataset-1_bow_tired_001.bvh@1.20-5.17s
- error_m: 0.0955
  gesture: BOW
  span: dataset-1_bow_childish_001.bvh@0.07-3.00s
skipped_captures: []
