# RGB + HA + VA maps concatenated at the input (5 channels), as in the paper's Table 2.
at: input
norm: scale   # scale: angle / 45 deg (keeps absolute angles) | minmax: released code's [0, 1]
