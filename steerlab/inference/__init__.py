"""Running a trained network outside training: the one streaming step (``streaming``: a raw
camera frame to degrees, for closed-loop driving, prediction and the exported models), the
crop and size rules for another camera (``framing``), frame sources (``frames``), the
predictor over recordings (``predictor``), the ONNX / TorchScript export (``export``) and the
chessboard calibration of a camera (``chessboard``)."""
