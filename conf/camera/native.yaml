# The camera's own frames, as the paper ran them: dataset.crop, then the resize to
# data.width x data.height (each sequence's camera as it was; the orientation maps describe it).
mode: native    # native | canonical (docs/datasets.md#the-canonical-camera)
# the canonical camera's pinhole (camera=canonical only); null here
fx: null
fy: null
cx: null
cy: null
