# What `rmdb db build` makes the motion database from (thesis 3.4). Capture paths are relative
# to --data (default ../shared/data). Gestures listed under `captured` get their examples from
# the captures: the reference clip is searched for in every capture with Bag-of-motion-features
# and DP refinement (no labels needed), the best spans are retargeted onto the robot, and any
# `labelled` clips are added as given. Every other gesture is rendered from its authored
# keyframes under database/gestures with variations.
captures:
  - {source: "bvh:bandai/set1"}       # FORMAT:DIR; skeleton guessed from the markers, or set `skeleton:`
  - {source: "bvh:bandai/set2"}
retarget_max_error_m: 0.08            # a span the robot follows worse than this (RMS at elbows and wrists) is rejected
captured:
  BOW:
    reference: "bvh:bandai/set1/dataset-1_bow_active_001.bvh"   # FORMAT:FILE[@start_s-end_s]
    examples: 10                      # the search's next best spans after these are not bows
    label: bow                        # optional: report how many found spans carry this file-name label
  BYEBYE_BOTH:
    reference: "bvh:bandai/set2/dataset-2_wave-both-hands_normal_001.bvh"
    examples: 12
    label: wave-both-hands
    labelled: []                      # optional clips taken as they are: FORMAT:FILE[@start_s-end_s]
attribution: >-
  Captured gestures are derived from the Bandai-Namco-Research-Motiondataset (Kobayashi et al.
  2023), CC BY-NC 4.0: non-commercial use only, with attribution.
