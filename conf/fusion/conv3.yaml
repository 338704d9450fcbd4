# HA/VA maps resized to conv3's output and concatenated to it (the next layer sees 2 extra channels).
at: conv3
norm: scale   # scale: angle / 45 deg (keeps absolute angles) | minmax: released code's [0, 1]
