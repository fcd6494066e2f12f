# rmdb-runtime default configuration: mock hardware, the shipped robot description and
# gestures. Relative paths are relative to this file. Every key is validated at start-up;
# a bad value is reported with this file's name and the key's line. These comments are the
# settings' documentation; types, defaults and bounds are declared in rmdb_runtime/config.py
# (driver options in each backend's module), a key left out takes its declared default.
robot:
  description: database/robot.yaml

clock: real                   # real | virtual (tests and fast demos)

executor:
  rate_hz: 30                 # setpoint rate to the robot (thesis 5.2)
  blend_frames: 10            # m of the Motion Graph blend, eq. 3.11-3.12, on interrupt
  handback_s: 0.5             # a layer that lets go of a DOF hands it back over this time
  shutdown_ease_s: 2.0        # minimum time to ease to neutral on SIGTERM/SIGINT
  shutdown_link_wait_s: 5.0   # the ease waits this long for a lost driver link, then the robot holds
  interruptible: true         # false: a new gesture waits for the current one (thesis "UI")
  layers: [gaze, gesture, face]   # low to high priority where masks overlap
  stats_window_ticks: 9000    # per-tick lateness/computation kept for percentiles (5 min)
  clamp_log_interval_s: 5.0   # clamps are counted always, logged at most this often
  planner: process            # transitions planned in a worker process | thread | inline | blend (no planner)
  plan_lookahead_ticks: 2     # planning time (ticks) for a transition; its lead frames go first
  realtime_priority: 50       # the event loop at SCHED_FIFO 50 (as ros2_control's loop); 0: off. Not permitted: a warning, normal scheduling

transition:                   # interruptible motion planning (thesis 3.5.4)
  blend_threshold_rad: 0.35   # closer than this to B's start: the Motion Graph blend
  search_tolerance_m: 0.02    # collision sampling during the search (surface travel)
  verify_tolerance_m: 0.005   # ... when verifying the final transition
  budget_s: 0.1               # later than this: ease to a stop on the current path, re-plan
  rrt_step_rad: 0.5           # multi-subtree RRT: edge length (greedy extension in steps of this)
  rrt_connect_rad: 0.5        # subtrees join when this close
  rrt_subtrees: 4             # start, goal and random roots (the thesis' NUM_THREADS)
  rrt_max_nodes: 1500         # per search area before widening it (Fig. 3.13)
  rrt_margin_rad: 0.6         # first search area: straight-line box grown by this

driver:
  name: mock                  # mock | can | serial
  mock:
    time_constant_s: 0.12     # pneumatic lag of each channel
    damping_ratio: 0.9
    rate_limit_scale: 1.2     # valve flow limit, times the description's velocity limit
    substep_s: 0.002          # physics integration step
    record_frames: 18000      # commanded/measured frames kept in memory (10 min at 30 Hz)
    record_path: null         # npz written atomically at close, when set
  can:
    interface: socketcan      # any python-can interface: socketcan, pcan, kvaser, virtual...
    channel: can0
    bitrate: 1000000
    channel_map: null         # null: the packaged map (rmdb_runtime/drivers/channel_map.yaml); a copy for your calibration
    reconnect_initial_s: 0.1
    reconnect_max_s: 5.0
    in_flight_frames: 3       # after a link failure the robot may hold any of the last 3 frames sent
  serial:
    url: /dev/ttyUSB0         # any pyserial URL: /dev/ttyUSB0, loop://, socket://host:port
    baudrate: 115200
    write_timeout_s: 0.02
    channel_map: null
    reconnect_initial_s: 0.1
    reconnect_max_s: 5.0
    in_flight_frames: 3

control:
  socket_path: ~/.cache/rmdb/control.sock   # Unix socket, mode 0600
  max_line_bytes: 65536       # longer request lines are rejected with an error reply
  idle_timeout_s: 60          # a connection silent this long (or half-open) is closed

gestures:
  directory: database/gestures  # every gesture's declaration (layer, parameters) and keyframes
  database: database/motion     # thesis 3.4 motion database; null plays the keyframes instead
  correction: [POINT, PUNCH]    # key-pose IK after the Welsch blend (beyond the thesis); [] for none

kv:                           # the shared key-value store (thesis 5.3.1)
  backend: memory             # memory | redis
  url: redis://127.0.0.1:6379/0
  namespace: actroid1         # this robot's keys; several robots can share one Redis
  snapshot_path: null         # memory backend: JSON snapshot written atomically, reloaded at start

rules:                        # episode rules (thesis 5.3.2, appendix C)
  directory: rules            # hot-reloaded: edits take effect within poll_s
  poll_s: 0.25
  idle_s: 8.0                 # nobody spoke for this long: action rules (idle gaze, ...) fire
  parametric: true            # false: gestures at default parameters (the thesis' NP systems)
  language: en                # stop-word list of the keyword scorer
  stopwords_file: null        # function words of your own; null: the shipped stopwords/<language>.txt
  fallback_sentence: "Can you say it one more time, please?"
  robot_name: Actroid         # written to robot.name at start unless already set
  budget_s: 0.2               # wall time for one round of rule code (all preconditions + the
                              # chosen interaction; a posteffect gets the same): a rule over it
                              # is reported and skipped, the round answers with the others
  rule_budget_s: 0.05         # one rule's call; slower also counts as an overrun
  max_overruns: 3             # then the rule is disabled until its file changes (at once if
                              # it never returns)
  import_budget_s: 2.0        # one rule file's import at (re)load; over it: that file's error
  locations:                  # places rules point at, robot frame (x left, y up, z forward), m
    bathroom: [1.6, 0.9, 0.8]
    exit: [-1.8, 1.0, 1.2]
    reception: [0.3, 0.8, 2.5]
    elevator: [-1.0, 1.0, 2.0]

speech:                       # speech recognition (thesis 5.3.5)
  backend: text               # text (utterances via `rmdb hear`) | whisper (the one to use with a
                              # microphone: README "Talking to it") | pocketsphinx | vosk
  vosk_model: null            # a Vosk model directory (https://alphacephei.com/vosk/models)
  whisper_model: null         # a CTranslate2 Whisper model directory; null: the bundled tiny.en
  whisper_prompt: names       # none | names | keywords | phrases: what of the rules biases Whisper
  whisper_window_min_frames: 600    # the encoder's window: at least this many 10 ms frames ...
  whisper_window_pad_frames: 100    # ... and the utterance plus this many (0: Whisper's 30 s)
  whisper_beam_size: 1        # 1: greedy
  whisper_threads: 2
  whisper_min_speech_prob: 0.4  # a window Whisper finds less likely speech gives no words
  whisper_phrase_candidates: 4  # the rules' phrases that sound like what Whisper heard, scored against the audio (0: off)
  whisper_min_likelihood: 0.5   # ... one replaces the free reading at this likelihood per token relative to it
  whisper_prior_weight: 0.5     # ... after discounting this much of its score given silence
  whisper_max_phrase_distance: 0.8  # ... among phrases this close in sound (phone edits per phone of the whole reading; 1: all)
  device: null                # sounddevice input device; null: the system default
  vad_window_s: 0.3           # end-of-utterance detection window
  vad_ratio: 0.9
  vad_mode: 1                 # 0 lenient .. 3 aggressive
  speculate_s: 0.09           # whisper: this much silence starts a decode while the endpointer waits
  names: []                   # names scored 100 (Table 5.1) and listened for; names visitors tell
                              # the robot are added from the KV store (names.<name>)
  rules_vocabulary: true      # the recogniser listens for the rules' words, phrases and names
  phrase_weight: 0.5          # biased language model: unigram share of the rules' phrases
  general_share: 0.2          # ... and the mass left for other words after a phrase's words
  min_confidence: 0.0         # a word heard with less confidence is no keyword
  phrase_grammar: false       # also decode with a grammar of the declared phrases (sensors/phrase_grammar.py)
  min_agreement: 0.5          # ... whose reading is kept at this word agreement with the model's
  streaming: false            # true: decode while the visitor speaks (less accurate here)
  virtual_latency:            # virtual clock (rmdb demo/experiment): the recogniser hands an utterance
                              # over base_s + per_speech_s x its length after its end mark (rmdb bench
                              # recogniser-latency, CPU-time fit: pocketsphinx, streaming false)
    base_s: 0.294
    per_speech_s: 0.177
  virtual_latency_s: null     # virtual clock: a fixed recogniser latency instead (s)

gaze:                         # the gaze layer (Table 3.2 #1, appendix B)
  track_speaker: true         # follow whoever speaks; neck gestures (BOW, YES, NO) take over and hand back
  update_s: 0.1
  min_change_rad: 0.05        # target moves smaller than this are not chased
  alpha: 0.5                  # eq. B.3: how much of a small gaze the eyes take
  approach_s: 0.5             # min-jerk turn toward a new target

tts:                          # speech output (thesis 5.3.4)
  backend: silent             # silent (timing only) | espeak (espeak-ng)
  voice: en                   # espeak-ng voice
  output: wav                 # sounddevice (a sound card) | wav (files in wav_dir) | none
  wav_dir: ~/.cache/rmdb/speech
  words_per_s: 2.5            # the silent voice's pace

camera:                       # speaker detection (thesis 5.3.4)
  backend: none               # none (people via `rmdb person`) | opencv
  source: "0"                 # camera index, device path, or a video/image file
  width_px: 640
  height_px: 480
  fps: 30.0                   # frames analysed per second (video files are paced to it)
  focal_px: 600.0             # pinhole focal length; principal point at the image centre
  position_m: [0.0, 1.15, 0.12]   # camera in the robot frame (x left, y up, z forward)
  yaw_rad: 0.0
  pitch_rad: 0.0              # positive looks down
  face_width_m: 0.15          # a face this wide gives the distance from its size in pixels
  scale_factor: 1.15          # Haar cascade pyramid step
  min_neighbors: 5
  min_face_px: 40
  detect_width_px: 400        # frames are downscaled to this width for detection: faces from
                              # about 60 px of a 640 px frame (1.5 m) up; raise it for farther people
  equalize: none              # none | global | clahe: contrast before the cascade (global
                              # equalisation made detection depend on how much background shows)
  tape_hsv:                   # microphone tape colours, OpenCV HSV (hue 0-179): lo..hi
    yellow: [24, 120, 150, 35, 255, 255]
    blue: [100, 150, 80, 125, 255, 255]
  min_tape_px: 150            # smaller colour blobs are not microphones
  track_max_jump_m: 0.5       # a face further than this from a track starts a new person
  retry_s: 2.0                # a camera that fails is reopened after this long

logging:
  level: INFO
  interactions_path: ~/.cache/rmdb/interactions.jsonl   # one JSON line per interaction

recording:                   # the daemon records its own state stream (MCAP; rmdb replay reads it)
  path: null                 # e.g. ~/.cache/rmdb/session.mcap; null: off
  topics: null               # null: every topic (rmdb watch --help lists them)
  rate_hz: 30.0              # sampled topics' rate in the recording
  chunk_s: 1.0               # chunks fsynced this often: a crash loses at most this much

console:                      # the web operator console (README "The operator console")
  listen: null                # host:port, e.g. 127.0.0.1:8765; null: off. Loopback only unless
  allow_remote: false         #   allow_remote; every request needs the token printed at start
  rate_hz: 30.0               # joints stream to each browser (the 3D view)
  status_rate_hz: 5.0         # the other sampled topics to each browser (the panels)
  queue_len: 256              # messages a browser may fall behind before it is dropped
