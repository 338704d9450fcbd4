# The built-in driving simulator, generated once into ${paths.data_dir}/sim/<config hash>/.
name: sim    # reader: sim (built-in simulator) | folder (steerlab's own format)
root: ${paths.data_dir}/sim
progress: true
# raw-image rows/cols (pixels, Python slices) kept before the resize to data.height x data.width;
# these are steerlab.sim.config.DEFAULT_CROP for the default 320x160 raw images
crop: {top: 56, bottom: 128, left: 0, right: 320}
# steerlab.sim.SimConfig fields (angles in degrees, lengths in metres, speeds in m/s)
sim:
  seed: 0
  n_train: 24
  n_val: 4
  n_test: 6
  frames_per_sequence: 250
  workers: 2   # processes generating sequences (does not change the data)
