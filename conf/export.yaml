# Export a trained network: python -m steerlab.export ckpt=PATH [formats=[onnx]]
# Writes steering_step.* (one frame, LSTM state in and out) and steering_clip.* (whole clips) as
# ONNX and TorchScript, checks each against PyTorch (max |error| in degrees) and writes
# export.json (input names, shapes, the checkpoint's preprocessing) into the run folder.
defaults:
  - paths: default
  - hydra: default
  - override hydra/job_logging: none
  - override hydra/hydra_logging: none
  - _self_

task_name: export
ckpt: ???                     # a training checkpoint (.ckpt)
formats: [onnx, torchscript]  # onnx | torchscript
tolerance_deg: 1.0e-4         # largest accepted |exported - PyTorch| (degrees)

hydra:
  run:
    dir: ${paths.outputs_dir}/export/${now:%Y-%m-%d_%H-%M-%S}
