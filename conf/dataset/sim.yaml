# The built-in driving simulator, generated once into ${paths.data_dir}/sim/<config hash>/.
name: sim    # reader: sim | folder | livi | pandora | udacity | udacity_sim (docs/datasets.md)
root: ${paths.data_dir}/sim
progress: true
on_bad_frame: error     # error: stop and list every problem | skip: drop bad frames
# folders of further training sequences in the folder format, added to the train split
# (python -m steerlab.dagger fills it with its aggregated drives; docs/closed-loop.md)
extra_train: []
# raw-image rows/cols (pixels, Python slices) kept before the resize to data.height x data.width;
# these are steerlab.sim.config.DEFAULT_CROP for the default 320x160 raw images
crop: {top: 56, bottom: 128, left: 0, right: 320}
# steerlab.sim.SimConfig fields (angles in degrees, lengths in metres, speeds in m/s)
sim:
  scenario: rural   # rural | highway | urban | obstacles | mixed (steerlab/sim/scenario.py)
  seed: 0
  n_train: 100
  n_val: 20
  n_test: 20
  frames_per_sequence: 80       # 8 s at 10 Hz; many short sequences = many roads and cameras
  principal_offset_frac: 0.03   # max |cx - centre| / width (and cy / height)
  hfov_deg_range: [50.0, 80.0]  # horizontal field of view per sequence, degrees
  # a held-out camera for the test split and for driving (camera-shift experiments):
  test_hfov_deg_range: null         # degrees, e.g. [85.0, 90.0]; null = as train/val
  test_principal_shift_frac: null   # fixed (cx, cy) offset / (width, height), e.g. [0.08, 0.0]
  # PilotNet viewpoint augmentation (docs/simulator.md): extra copies of each TRAIN sequence
  # seen from poses shifted sideways and yawed off the driven path, labelled with the expert's
  # command from there; 0 = off (0..10 copies)
  viewpoint_copies: 0
  viewpoint_shift_m_range: [0.2, 1.0]   # |sideways shift|, metres (sign drawn at random)
  viewpoint_yaw_deg_range: [0.0, 5.0]   # |yaw|, degrees (sign drawn at random)
  workers: 2   # processes generating sequences (does not change the data)
