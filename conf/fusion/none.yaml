# RGB only (3 input channels).
at: none
norm: scale   # orientation map normalisation (unused here): scale | minmax
