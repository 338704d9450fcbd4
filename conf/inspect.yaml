# Data set inspector: python -m steerlab.inspect dataset=NAME dataset.root=PATH [output=json]
# Prints per split the sequences, frames, steering statistics (degrees), the camera as the network
# sees it, and every problem found (file:line: message); writes the steering histogram (PNG).
# Problems in the data are listed, not fatal (exit code 0); a bad option exits 2.
defaults:
  - dataset: sim
  - paths: default
  - override hydra/job_logging: none
  - override hydra/hydra_logging: none
  - _self_

output: text         # text | json (exactly one JSON object on stdout; the rest goes to stderr)
check_images: true   # decode every image once (missing, empty, undecodable, wrong size);
                     # false = only the problems the reader finds while parsing labels
data:                # the network input size the intrinsics are given for (as in train.yaml)
  height: 66         # pixels
  width: 200
# where the per-split steering histogram (PNG) goes; null = do not write it. Not written when
# no split has labels. A relative path is relative to the current directory.
histogram: ${paths.output_dir}/steering_histogram.png

hydra:
  run:
    dir: ${paths.outputs_dir}/inspect/${now:%Y-%m-%d_%H-%M-%S}
  output_subdir: null
  job:
    chdir: false
