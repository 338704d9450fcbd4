_target_: lightning.pytorch.Trainer
default_root_dir: ${paths.output_dir}
min_epochs: 1
max_epochs: 12
accelerator: cpu
devices: 1
precision: auto          # auto: bf16-mixed where the CPU/GPU has fast bfloat16, else 32-true / 16-mixed (steerlab/training/compute.py); 32-true: float32 everywhere
gradient_clip_val: 10.0
check_val_every_n_epoch: 1
log_every_n_steps: 10
deterministic: false
enable_model_summary: true
profiler: null            # simple | advanced | pytorch: where training time goes (benchmarks/README.md)
num_sanity_val_steps: 0
