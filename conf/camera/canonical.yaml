# Every frame warped once into one fixed pinhole with a level horizon (steerlab/data/canonical.py):
# from each sequence's calibration (fx, fy, cx, cy, distortion) and its mount's pitch/yaw/roll
# (degrees; level where the calibration has none), at the network's data.width x data.height.
# dataset.crop is not used: the canonical view decides what the network sees. A camera whose
# frame cannot cover the whole canonical view is refused, naming its sequence.
mode: canonical
# network pixels (at data.width x data.height = 200x66): a 45.2 x 15.5 degree view, the horizon
# at row cy; every camera of the simulator's default ranges covers it (hfov 50-80 degrees,
# principal point +-3 %, pitch 1-5 degrees down)
fx: 240.0
fy: 240.0
cx: 99.5
cy: 12.0
