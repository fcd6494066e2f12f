attribution: 'Captured gestures are derived from the Bandai-Namco-Research-Motiondataset
  (Kobayashi et al. 2023, CC BY-NC 4.0: non-commercial use only, with attribution)
  and the MSRC-12 Kinect Gesture Dataset (Fothergill et al., CHI 2012, Microsoft Research;
  non-commercial research use).'
build_s: 74.1
built_with:
  code_commit: b57c9556c052fea11d0a4a61a2022075d6d455e5
  numba: 0.68.1
  numpy: 2.4.6
  scipy: 1.17.1
gestures:
  BOW:
    data: 'Captured gestures are derived from the Bandai-Namco-Research-Motiondataset
      (Kobayashi et al. 2023, CC BY-NC 4.0: non-commercial use only, with attribution)
      and the MSRC-12 Kinect Gesture Dataset (Fothergill et al., CHI 2012, Microsoft
      Research; non-commercial research use).'
    declared_in: build.yaml
    examples_captured: 12
    examples_with_the_right_label: 10/12
    found_spans_with_the_right_label: 24/29
    labelled_clips_used: 0
    labels:
    - bow
    - G7
    max_stretch: 2.0
    mirrored_from_the_right_hand: 0
    reference_time_stretch: 2.0
    references:
    - bandai/set1/dataset-1_bow_active_001.bvh
    - msrc12/P1_2_7_p04.csv@6.50-9.00s
    rejected:
      retargeting_error: 0
      self_collision: 17
      velocity: 0
    retarget_max_error_m: 0.08
    right_label_share: 0.828
    source: captures
    spans_found: 29
    time_stretch_per_example:
    - 2.0
    - 2.0
    - 2.0
    - 1.61
    - 2.0
    - 2.0
    - 2.0
    - 1.31
    - 2.0
    - 2.0
    - 2.0
    - 1.0
  BYEBYE:
    data: 'Captured gestures are derived from the Bandai-Namco-Research-Motiondataset
      (Kobayashi et al. 2023, CC BY-NC 4.0: non-commercial use only, with attribution)
      and the MSRC-12 Kinect Gesture Dataset (Fothergill et al., CHI 2012, Microsoft
      Research; non-commercial research use).'
    declared_in: build.yaml
    examples_captured: 10
    examples_with_the_right_label: 10/10
    found_spans_with_the_right_label: 10/10
    labelled_clips_used: 0
    labels:
    - wave-right-hand
    - wave-left-hand
    - bye
    max_stretch: 2.0
    mirrored_from_the_right_hand: 5
    reference_time_stretch: 2.0
    references:
    - bandai/set2/dataset-2_wave-right-hand_normal_001.bvh
    - bandai/set2/dataset-2_wave-left-hand_normal_001.bvh
    rejected:
      retargeting_error: 0
      self_collision: 0
      velocity: 0
    retarget_max_error_m: 0.08
    right_label_share: 1.0
    source: captures
    spans_found: 10
    time_stretch_per_example:
    - 2.0
    - 2.0
    - 2.0
    - 2.0
    - 2.0
    - 2.0
    - 2.0
    - 2.0
    - 2.0
    - 2.0
  BYEBYE_BOTH:
    data: 'Captured gestures are derived from the Bandai-Namco-Research-Motiondataset
      (Kobayashi et al. 2023, CC BY-NC 4.0: non-commercial use only, with attribution)
      and the MSRC-12 Kinect Gesture Dataset (Fothergill et al., CHI 2012, Microsoft
      Research; non-commercial research use).'
    declared_in: build.yaml
    examples_captured: 12
    examples_with_the_right_label: 12/12
    found_spans_with_the_right_label: 12/12
    labelled_clips_used: 0
    labels:
    - wave-both-hands
    max_stretch: 2.0
    mirrored_from_the_right_hand: 0
    reference_time_stretch: 2.0
    references:
    - bandai/set2/dataset-2_wave-both-hands_normal_001.bvh
    rejected:
      retargeting_error: 0
      self_collision: 0
      velocity: 0
    retarget_max_error_m: 0.08
    right_label_share: 1.0
    source: captures
    spans_found: 12
    time_stretch_per_example:
    - 2.0
    - 2.0
    - 2.0
    - 2.0
    - 2.0
    - 2.0
    - 1.11
    - 1.42
    - 1.32
    - 1.36
    - 1.34
    - 1.0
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
    captured_hand_range_m:
      x:
      - 0.298
      - 0.577
      y:
      - -0.085
      - 0.472
      z:
      - -0.112
      - 0.736
    coverage_captured_share: 0.0
    coverage_radius_m: 0.1
    data: 'Captured gestures are derived from the Bandai-Namco-Research-Motiondataset
      (Kobayashi et al. 2023, CC BY-NC 4.0: non-commercial use only, with attribution)
      and the MSRC-12 Kinect Gesture Dataset (Fothergill et al., CHI 2012, Microsoft
      Research; non-commercial research use).'
    declared_in: build.yaml
    examples_captured: 10
    examples_with_the_right_label: 8/10
    fill_points_self_colliding: 6
    filled_blends: 12
    found_spans_with_the_right_label: 10/12
    labelled_clips_used: 0
    labels:
    - guide
    max_stretch: 2.0
    mirrored_from_the_right_hand: 9
    reference_time_stretch: 2.0
    references:
    - bandai/set1/dataset-1_guide_giant_001.bvh
    - bandai/set1/dataset-1_guide_masculinity_001.bvh
    - bandai/set1/dataset-1_guide_active_001.bvh
    rejected:
      retargeting_error: 0
      self_collision: 2
      velocity: 0
    retarget_max_error_m: 0.08
    right_label_share: 0.833
    source: captures
    spans_found: 12
    time_stretch_per_example:
    - 2.0
    - 1.83
    - 2.0
    - 1.0
    - 1.0
    - 2.0
    - 1.0
    - 2.0
    - 1.92
    - 1.01
  POINT_AT_MYSELF:
    examples: 10
    file: database/gestures/POINT_AT_MYSELF.yaml
    source: authored keyframes
    varied:
    - speed
  PUNCH:
    captured_hand_range_m:
      x:
      - 0.316
      - 0.626
      y:
      - -0.005
      - 0.455
      z:
      - 0.294
      - 0.533
    coverage_captured_share: 0.0
    coverage_radius_m: 0.1
    data: 'Captured gestures are derived from the Bandai-Namco-Research-Motiondataset
      (Kobayashi et al. 2023, CC BY-NC 4.0: non-commercial use only, with attribution)
      and the MSRC-12 Kinect Gesture Dataset (Fothergill et al., CHI 2012, Microsoft
      Research; non-commercial research use).'
    declared_in: build.yaml
    examples_captured: 10
    examples_with_the_right_label: 7/10
    fill_points_self_colliding: 9
    filled_blends: 9
    found_spans_with_the_right_label: 16/20
    labelled_clips_used: 0
    labels:
    - G3
    - punch
    max_stretch: 2.0
    mirrored_from_the_right_hand: 10
    reference_time_stretch: 2.0
    references:
    - msrc12/P1_2_3_p04.csv@15.60-16.90s
    rejected:
      retargeting_error: 0
      self_collision: 7
      velocity: 3
    retarget_max_error_m: 0.08
    right_label_share: 0.8
    source: captures
    spans_found: 20
    time_stretch_per_example:
    - 2.0
    - 2.0
    - 2.0
    - 2.0
    - 2.0
    - 2.0
    - 2.0
    - 2.0
    - 2.0
    - 2.0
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
    data: 'Captured gestures are derived from the Bandai-Namco-Research-Motiondataset
      (Kobayashi et al. 2023, CC BY-NC 4.0: non-commercial use only, with attribution)
      and the MSRC-12 Kinect Gesture Dataset (Fothergill et al., CHI 2012, Microsoft
      Research; non-commercial research use).'
    declared_in: build.yaml
    examples_captured: 12
    examples_with_the_right_label: 12/12
    found_spans_with_the_right_label: 12/12
    labelled_clips_used: 0
    labels:
    - G1
    max_stretch: 2.0
    mirrored_from_the_right_hand: 0
    reference_time_stretch: 2.0
    references:
    - msrc12/P1_2_1_p04.csv@14.00-17.50s
    rejected:
      retargeting_error: 0
      self_collision: 0
      velocity: 0
    retarget_max_error_m: 0.08
    right_label_share: 1.0
    source: captures
    spans_found: 12
    time_stretch_per_example:
    - 2.0
    - 2.0
    - 2.0
    - 2.0
    - 2.0
    - 2.0
    - 2.0
    - 2.0
    - 2.0
    - 2.0
    - 2.0
    - 2.0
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
  reason: self_collision
  span: bandai/set1/dataset-1_bow_happy_001.bvh@0.50-3.83s
- error_m: 0.0
  gesture: BOW
  reason: self_collision
  span: msrc12/P1_2_7_p04.csv@19.87-22.17s
- error_m: 0.0
  gesture: BOW
  reason: self_collision
  span: bandai/set1/dataset-1_bow_tired_001.bvh@1.40-4.93s
- error_m: 0.0
  gesture: BOW
  reason: self_collision
  span: msrc12/P1_2_7_p04.csv@29.37-31.57s
- error_m: 0.0
  gesture: BOW
  reason: self_collision
  span: msrc12/P1_2_7_p04.csv@23.07-25.37s
- error_m: 0.0129
  gesture: BOW
  reason: self_collision
  span: msrc12/P3_1_7A_p01.csv@13.07-16.00s
- error_m: 0.0002
  gesture: BOW
  reason: self_collision
  span: msrc12/P1_2_7_p04.csv@26.33-28.53s
- error_m: 0.0
  gesture: BOW
  reason: self_collision
  span: msrc12/P1_2_7_p04.csv@13.40-15.73s
- error_m: 0.0
  gesture: BOW
  reason: self_collision
  span: msrc12/P2_2_2A_p05.csv@14.80-17.93s
- error_m: 0.0
  gesture: BOW
  reason: self_collision
  span: msrc12/P2_2_2A_p05.csv@20.13-23.37s
- error_m: 0.0014
  gesture: BOW
  reason: self_collision
  span: msrc12/P1_2_7_p08.csv@20.47-23.90s
- error_m: 0.0002
  gesture: BOW
  reason: self_collision
  span: msrc12/P2_2_7_p05.csv@3.70-5.83s
- error_m: 0.0028
  gesture: BOW
  reason: self_collision
  span: msrc12/P1_2_7_p08.csv@8.40-11.53s
- error_m: 0.0
  gesture: BOW
  reason: self_collision
  span: msrc12/P2_2_2A_p05.csv@17.53-20.57s
- error_m: 0.0005
  gesture: BOW
  reason: self_collision
  span: msrc12/P2_2_7_p05.csv@6.60-8.70s
- error_m: 0.0044
  gesture: BOW
  reason: self_collision
  span: msrc12/P3_1_7A_p01.csv@10.37-13.67s
- error_m: 0.0002
  gesture: BOW
  reason: self_collision
  span: msrc12/P2_2_7_p05.csv@15.50-17.57s
- error_m: 0.0
  gesture: POINT
  reason: self_collision
  span: bandai/set1/dataset-1_guide_tired_001.bvh@0.00-2.70s
- error_m: 0.0
  gesture: POINT
  reason: self_collision
  span: bandai/set1/dataset-1_guide_chimpira_001.bvh@1.03-6.10s
- error_m: 0.0065
  gesture: PUNCH
  reason: self_collision
  span: msrc12/P1_2_3_p04.csv@15.60-16.90s
- error_m: 0.0006
  gesture: PUNCH
  reason: self_collision
  span: msrc12/P1_2_3_p04.csv@22.67-24.20s
- error_m: 0.0033
  gesture: PUNCH
  reason: self_collision
  span: msrc12/P1_2_3_p04.csv@18.97-20.33s
- error_m: 0.0024
  gesture: PUNCH
  reason: self_collision
  span: msrc12/P1_2_3_p04.csv@11.37-12.70s
- error_m: 0.031
  gesture: PUNCH
  reason: velocity
  span: msrc12/P1_2_3_p04.csv@42.63-43.80s
  velocity_stray_rad: 0.39
- error_m: 0.0229
  gesture: PUNCH
  reason: velocity
  span: msrc12/P1_2_3_p04.csv@36.53-37.50s
  velocity_stray_rad: 0.33
- error_m: 0.0023
  gesture: PUNCH
  reason: self_collision
  span: msrc12/P1_2_3_p04.csv@33.37-34.43s
- error_m: 0.018
  gesture: PUNCH
  reason: self_collision
  span: msrc12/P1_2_8_p04.csv@23.83-24.90s
- error_m: 0.0165
  gesture: PUNCH
  reason: self_collision
  span: msrc12/P1_2_3_p08.csv@16.93-17.80s
- error_m: 0.0502
  gesture: PUNCH
  reason: velocity
  span: msrc12/P1_2_3_p08.csv@12.43-13.47s
  velocity_stray_rad: 0.558
skipped_captures: []
source_files_sha256:
  bandai/set1/dataset-1_bow_active_001.bvh: dfca1bec17dbb0d9b105fb48d2ac35cd43961689704a1015694ddc66e05dac49
  bandai/set1/dataset-1_bow_chimpira_001.bvh: 5aee31b7831464d27766b277981080f12fb3df119442fc8902108df0948b8862
  bandai/set1/dataset-1_bow_giant_001.bvh: 8babdb4cf2f8ca146e38ea83953232f99a2d26604ccdb6be9eb4f8135d8a1b9f
  bandai/set1/dataset-1_bow_happy_001.bvh: a619ac647ac4ef011cc5bf115ed37c359f1c42630b32a85fc0187ee19d48c501
  bandai/set1/dataset-1_bow_masculinity_001.bvh: 197bb1ad63bd63c7d1e67514b16de1cb55925fd9d152ad231751243c3fdb4a20
  bandai/set1/dataset-1_bow_normal_001.bvh: 4e390b9c92caf7bb92b49bb0b5df72cf6e9f48900656b55a100a77b6bab0946b
  bandai/set1/dataset-1_bow_tired_001.bvh: 5b88224bce01b0594698f94157962a17490b4ab7cbd795d873154ab40a1b1eaa
  bandai/set1/dataset-1_bye_angry_001.bvh: 79e46492cc2de435dfdcd30ad7d91e3dd0efa7d8dbd915a937004ba5f8eb1e20
  bandai/set1/dataset-1_call_normal_001.bvh: 7f12a26a95051efe5ec04f277bdd4ed6a9a9f6141faeefe3511efcb729e79765
  bandai/set1/dataset-1_guide_active_001.bvh: 1249b64fe678a83ce48a6cb81c5e353e2d887d2775d90a727ed757eda4138ac6
  bandai/set1/dataset-1_guide_angry_001.bvh: 049efe4527b6659f1c9b7fbae10a4eb574b95552ad3dbf90279f5e7eeb7dfd6c
  bandai/set1/dataset-1_guide_chimpira_001.bvh: 35ef97fdb15add64e72c59394ff67feff98917aec30af2b09d61c3be05463b41
  bandai/set1/dataset-1_guide_giant_001.bvh: c45109b4df39087a8350fc65f194939f50304731e5e9bd33e2131bf7b11ab10e
  bandai/set1/dataset-1_guide_masculinity_001.bvh: 62b561118b40200d8439e5358facff65bcbdb182adab52fc09a4b8b511f0ab87
  bandai/set1/dataset-1_guide_musical_001.bvh: 572292b8c4d83791add729e3b5db2aaffbce28317ccf76458a72c24637d0b013
  bandai/set1/dataset-1_guide_old_001.bvh: ac26765b8c5269ef009ba09ed82137a63dab1c122e824ed976d7adc9d0856886
  bandai/set1/dataset-1_guide_proud_001.bvh: 088f262fe78f8d9e3ffa4ccd4ca84051b7ab26367426816c197fa9801fcf8005
  bandai/set1/dataset-1_guide_tired_001.bvh: 9c24e0b6b3ee6d22fbe7674fd1a54a4b7497a0b60e3c56181a2f3b1d5cbdc074
  bandai/set2/dataset-2_wave-both-hands_feminine_002.bvh: 0ecbd519904d8f18abc361559587634251a726561b11d7c2035e0fe1040d6d5a
  bandai/set2/dataset-2_wave-both-hands_feminine_003.bvh: 99b60b2bfc5244d5e16845f2798ce4dd2473918027aac6ca61655860010ab350
  bandai/set2/dataset-2_wave-both-hands_feminine_004.bvh: d2ab23ea30c4c55d512c133e0ded16cfbb61547b73d98f4ec120d9e71ed19c64
  bandai/set2/dataset-2_wave-both-hands_feminine_005.bvh: 4ecd1c73d1bf998afd8d26c771345996a2cd728fce9cfeb9a832f0738528d9b6
  bandai/set2/dataset-2_wave-both-hands_feminine_006.bvh: 6865a641072687473d3a326b7bf92e728c4b3cf26e5d62617b059b9deb930c35
  bandai/set2/dataset-2_wave-both-hands_normal_001.bvh: 5f24d6bc676895fd6c679a280a4fc2ec111b35f5436dcfcbc712f21582fa811b
  bandai/set2/dataset-2_wave-both-hands_normal_002.bvh: 78d0652bf386f2f81597b0736e8ac42ffba40caf07ae94aae76066456f236a68
  bandai/set2/dataset-2_wave-both-hands_normal_003.bvh: bf544aee101287d376788ccb1fe17d9c20cd578fc7fcb23958ca704bdd44fbc9
  bandai/set2/dataset-2_wave-both-hands_normal_004.bvh: 85bc6478a9594769db5ebafc1d665134d5a65e6fdde6fc9c7ab2e5d6cbe450a3
  bandai/set2/dataset-2_wave-both-hands_normal_005.bvh: dab84774ba9ed76becab4f4c226cc823d4def4873f1007c04d7215ad5109eb1c
  bandai/set2/dataset-2_wave-both-hands_normal_006.bvh: 2f1ab79120178f731703a8420376129c29668df4fdc16b7ef130a882982bc42f
  bandai/set2/dataset-2_wave-left-hand_normal_001.bvh: 8d0b36f131e7509e7cc107b082a048b0c5b3f65e3251342ec8c0501a5133f5f6
  bandai/set2/dataset-2_wave-left-hand_normal_002.bvh: 500a49b2b2000e606119a90919e3f8c225acefdc81a62d57bc52bdc5439edca4
  bandai/set2/dataset-2_wave-left-hand_normal_003.bvh: 924401118783de8d9be11e6eeda02e4cb09b39bd2dcfe6dc52e8ac64139df501
  bandai/set2/dataset-2_wave-left-hand_normal_004.bvh: 7369f694547fe17fcfc08de8921963c67f803eb0feb24d06e6fc5fcf04a4aeaf
  bandai/set2/dataset-2_wave-left-hand_normal_005.bvh: b0df1f61048c3528ef710ac08fd06d31c9415c40d23e027fe5a88a468f63210e
  bandai/set2/dataset-2_wave-right-hand_normal_001.bvh: d0e1907bcaa25c6ee0596a9e652b226c532e9af4c01eb860a4bd7487ab2c7c15
  bandai/set2/dataset-2_wave-right-hand_normal_002.bvh: 799b78097fc26edf0a24978959a9ccca60407aab7aa13990b6d57abef9901ded
  bandai/set2/dataset-2_wave-right-hand_normal_003.bvh: a94eeb3feeebf01ef98bc3152c3a47bc324a583265ca5d2e125966d39db5e22c
  bandai/set2/dataset-2_wave-right-hand_normal_004.bvh: c3746676cfc0cedea8a185e1c906954bf2cdc7915f2b2fae1f92c709244d4116
  bandai/set2/dataset-2_wave-right-hand_normal_006.bvh: ab30b769a70987e79e1b4d5003ce0062a6af2b6257decdb0c3edd602e1cf61f0
  msrc12/P1_2_1_p04.csv: cc311fdf0a545a160c130d82695c03d81e0dcc5550476ea01e06dd4394ae362e
  msrc12/P1_2_3_p04.csv: fa867a41a9c8f7c1c0bd22ff560c2bf300791d6abb1fcc86ccce5ce6d0508e94
  msrc12/P1_2_3_p08.csv: ea873e9217a44cef0cdfcc3d4a9f541eb905515634106ca0378e1623c471d554
  msrc12/P1_2_7_p04.csv: 8132e06364e864294c1198a4a8aee6cba3230f5213f06f0caca294c8a67da358
  msrc12/P1_2_7_p08.csv: f5495b745f6b79b95a2acee8f37dd33cd6e63535e56811b0bf2a1d280bc4ed9a
  msrc12/P1_2_8_p04.csv: 414fbf50a59c316d05456addc833a1e8b56cdebf2385d5ca30be15670e764622
  msrc12/P2_1_1_p03.csv: 45e0cec9fab5e787bbc9011c9b452e495d4127b118cc9ea6d505ce83ab5cf2b3
  msrc12/P2_2_2A_p05.csv: c39d9759f37f2f2d4e32a5ae428151169304803b3395b1d35cf33fe08be06d3b
  msrc12/P2_2_7_p05.csv: aa2b2cb010c8998980b9c29783088fecb8159b4135638edceda8214bb65c9da4
  msrc12/P3_1_7A_p01.csv: fa2e8bb2d371d3c9a3375b964e5597b2b7b4d30a2f99c8c02e5ff3dc07d67c58
