# steerlab's folder format (docs/datasets.md, the folder format): dataset=folder dataset.root=PATH
name: folder
root: ???
# raw-image rows/cols kept before the resize to data.height x data.width (Python slices)
crop: {top: null, bottom: null, left: null, right: null}
split_ratios: [0.7, 0.15, 0.15]   # used only when root has no train/val/test folders
split_seed: 0
on_bad_frame: error     # error: stop and list every problem | skip: drop bad frames
progress: true
