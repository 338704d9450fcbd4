"""The profile summariser attributes samples to the innermost phase (no timing here)."""

import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def load(name):
    spec = importlib.util.spec_from_file_location(name, ROOT / "benchmarks" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_phase_is_the_innermost_marked_frame(tmp_path, capsys):
    s = load("pyspy_summary")
    step = "Adam.step (torch/optim/adam.py:10)"
    closure = "SteeringModule.training_step (steerlab/training/module.py:5)"
    assert s.phase_of(["main (x.py:1)", step, closure, "conv (c.py:2)"]) == (
        "train: forward + loss"
    )
    assert s.phase_of([step, "_single_tensor_adam (torch/optim/adam.py:3)"]) == (
        "train: optimiser (Adam, clipping)"
    )
    assert s.phase_of(["worker (w.py:1)", "Road.project_many (steerlab/sim/road.py:9)"]) == (
        "data: simulator"
    )
    assert s.phase_of(["main (x.py:1)"]).startswith("other")
    profile = tmp_path / "p.txt"
    profile.write_text(
        f"main (x.py:1);{step};{closure} 3\nmain (x.py:1);_engine_run_backward (g.py:1) 1\n"
    )
    s.summarise(str(profile), top=2)
    out = capsys.readouterr().out
    assert "4 samples" in out
    assert "train: forward + loss" in out and "75.0%" in out
    assert "train: backward" in out and "25.0%" in out
