# Closed-loop driving in the simulator: python -m steerlab.drive ckpt=PATH, or after training
# with closed_loop.enabled=true (experiment=closed_loop). docs/closed-loop.md.
enabled: false          # steerlab.train: drive the best checkpoint (best.ckpt) after testing it
scenarios: [highway, rural, urban, obstacles]   # steerlab.sim.scenario presets
episodes: 2             # per scenario, each on its own held-out road (never a training sequence)
distance_m: 500.0       # metres driven per episode
seed: 0                 # the driving seeds derive from this
max_path_error_m: 1.0   # intervention when the car is farther than this from the planned path (m)
takeover_s: 3.0         # seconds the virtual driver steers after an intervention
context: null           # reset the LSTM state every N frames; null = carry it (streaming)
baselines: true         # drive the expert and zero steering on the same roads too
baseline_cache: ${paths.cache_dir}/drive_baselines   # their drives, kept per road set (null = drive every time)
video: obstacles        # scenario whose first episode is written as MP4 (null = no video)
video_max_frames: 600   # frames of the video at most (10 Hz)
device: cpu             # torch device of the model (cuda for a GPU)
workers: 1              # processes driving the roads in parallel (each a copy of the model on one
                        # thread); the report is the same for any number (docs/closed-loop.md)
# SimConfig overrides for driving (e.g. {test_hfov_deg_range: [85, 90]}); by default the
# simulator config the model was trained on (or steerlab's defaults for other data sets)
sim: {}
