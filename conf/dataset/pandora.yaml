# PandoraDriving: dataset=pandora dataset.root=PATH (holding train/ val/ test/)
name: pandora
root: ???
camera: "00"            # image folder of the camera (camera 0, 1280x720)
# the authors' crop: rows [-433:-10] of the 720, full width (pixels, Python slices)
crop: {top: -433, bottom: -10, left: null, right: null}
calibration: null       # null: the authors' intrinsics (fx 1452.27, fy 1438.24, cx 607.19, cy 348.55)
on_bad_frame: error     # error: stop and list every problem | skip: drop bad frames
progress: true
