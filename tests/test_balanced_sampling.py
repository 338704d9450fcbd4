"""Balanced sampling of training clips (``steerlab.data.sampling``, ``data.sampling``): the
weights by steering magnitude, the draws they give, and that the default draws as before."""

from __future__ import annotations

from pathlib import Path

import mlflow
import numpy as np
import pytest
import torch
from lightning.pytorch.trainer.connectors.data_connector import _get_distributed_sampler
from lightning.pytorch.trainer.states import RunningStage
from lightning.pytorch.utilities.data import _is_dataloader_shuffled, _update_dataloader
from torch.utils.data import DataLoader, WeightedRandomSampler

from steerlab.data.cache import FrameCache, SequenceEntry
from steerlab.data.datamodule import ClipDataset, SteeringDataModule
from steerlab.data.dataset_sources import FolderSource
from steerlab.data.sampling import (
    ClipSampling,
    clip_magnitudes,
    clip_weights,
    dataset_magnitudes,
    draw_shares,
    weighted_sampler,
)
from steerlab.errors import ConfigError, key_scope

SEQ_LEN = 4
#: each clip's 4 labels: 6 clips in the bin [0, 5) deg, 3 in [5, 10), 1 in [10, 15)
CLIPS = [
    [0, 0, 0, 0],
    [1, -1, 1, -1],
    [2, 2, 2, 2],
    [-3, 3, -3, 3],
    [4, 4, 4, 4],
    [4.9, -4.9, 4.9, 4.9],
    [4, 6, -5, 5],  # mean |steering| 5: the second bin (mean steering 2.5 would be the first)
    [-7, -7, -7, -7],
    [9, 9, 9.9, 9],
    [12, 11, -13, 12],
]
BIN_OF_CLIP = np.array([0, 0, 0, 0, 0, 0, 1, 1, 1, 2])


def tiny_cache(tmp_path: Path) -> FrameCache:
    """One labelled sequence of ``CLIPS`` back to back (tiny blank frames)."""
    steering = np.array(CLIPS, np.float32).ravel()
    n = len(steering)
    entry = SequenceEntry("seq", "train", 0, n, {}, labelled=True)
    return FrameCache(
        path=tmp_path,
        frames=np.zeros((n, 3, 2, 2), np.uint8),
        steering_deg=steering,
        timestamps_s=np.arange(n) * 0.1,
        maps_rad=np.zeros((1, 2, 2, 2), np.float32),
        sequences=[entry],
        skipped=[],
        dropped_frames=0,
    )


def tiny_clips(tmp_path: Path) -> ClipDataset:
    cache = tiny_cache(tmp_path)
    return ClipDataset(cache, [0], np.zeros((1, 2, 2, 2), np.float32), SEQ_LEN, jitter=False)


# --------------------------------------------------------------------------- the weights
def test_magnitude_is_the_mean_absolute_steering_of_the_clip(tmp_path):
    ds = tiny_clips(tmp_path)
    assert len(ds) == len(CLIPS)
    want = [np.mean(np.abs(c)) for c in CLIPS]
    np.testing.assert_allclose(dataset_magnitudes(ds), want, rtol=1e-6)
    # unlabelled frames are left out; a clip with none labelled is 0
    steering = np.array([2, np.nan, -4, np.nan, np.nan, np.nan])
    np.testing.assert_allclose(clip_magnitudes(steering, [0, 2], 2), [2.0, 4.0])
    np.testing.assert_allclose(clip_magnitudes(steering, [3], 3), [0.0])


def test_weights_even_out_the_bins_power_1(tmp_path):
    # shares 6/10, 3/10, 1/10: weights 10/6, 10/3, 10 -> sum 30 -> 1/18, 1/9, 1/3 per clip
    w = clip_weights(tiny_clips(tmp_path), bin_deg=5.0, power=1.0)
    np.testing.assert_allclose(w, [1 / 18] * 6 + [1 / 9] * 3 + [1 / 3])
    for b in range(3):  # every bin gets a third of the draws
        assert w[b == BIN_OF_CLIP].sum() == pytest.approx(1 / 3)


def test_weights_power_one_half(tmp_path):
    # (1/share) ** 0.5: sqrt(10/6) = 1.29099, sqrt(10/3) = 1.82574, sqrt(10) = 3.16228;
    # sum 6 * 1.29099 + 3 * 1.82574 + 3.16228 = 16.38541
    w = clip_weights(tiny_clips(tmp_path), bin_deg=5.0, power=0.5)
    want = np.array([1.29099] * 6 + [1.82574] * 3 + [3.16228]) / 16.38541
    np.testing.assert_allclose(w, want, rtol=1e-4)


def test_power_0_is_uniform_and_bins_follow_bin_deg(tmp_path):
    ds = tiny_clips(tmp_path)
    np.testing.assert_allclose(clip_weights(ds, bin_deg=5.0, power=0.0), np.full(10, 0.1))
    # one bin holding every clip: uniform whatever the power
    np.testing.assert_allclose(clip_weights(ds, bin_deg=100.0, power=1.0), np.full(10, 0.1))
    # bins of 10 deg: 9 clips in [0, 10), 1 in [10, 20) -> 1/18 each and 1/2
    np.testing.assert_allclose(clip_weights(ds, bin_deg=10.0), [1 / 18] * 9 + [1 / 2])


def test_draw_shares_of_turns(tmp_path):
    ds = tiny_clips(tmp_path)
    mags = dataset_magnitudes(ds)
    # clips with mean |steering| >= 5: the last 4 of 10; balanced, 3 * 1/9 + 1/3 of the draws
    balanced, uniform = draw_shares(mags, clip_weights(ds))
    assert (balanced, uniform) == (pytest.approx(2 / 3), pytest.approx(0.4))


# --------------------------------------------------------------------------- the draws
def test_balanced_draws_hit_the_bins_in_proportion(tmp_path):
    ds = tiny_clips(tmp_path)
    torch.manual_seed(1)
    for power, want in ((1.0, [1 / 3, 1 / 3, 1 / 3]), (0.0, [0.6, 0.3, 0.1])):
        sampler = weighted_sampler(clip_weights(ds, power=power))
        assert isinstance(sampler, WeightedRandomSampler) and len(sampler) == len(ds)
        draws = np.concatenate([list(sampler) for _ in range(3000)])  # 3000 epochs of 10
        shares = np.bincount(BIN_OF_CLIP[draws], minlength=3) / len(draws)
        # a share's standard error is below 0.003: 0.02 is over 6 of them (and the seed is fixed)
        np.testing.assert_allclose(shares, want, atol=0.02)


def test_the_global_seed_decides_the_draws(tmp_path):
    w = clip_weights(tiny_clips(tmp_path))

    def two_epochs(seed: int) -> list[list[int]]:
        torch.manual_seed(seed)
        sampler = weighted_sampler(w)
        return [list(sampler), list(sampler)]

    a = two_epochs(3)
    assert a == two_epochs(3) and a != two_epochs(4)
    assert a[0] != a[1]  # each epoch draws anew


def test_lightning_splits_the_draws_between_processes(tmp_path):
    """With ``use_distributed_sampler`` Lightning wraps the loader's sampler in its
    ``DistributedSamplerWrapper``: processes seeded alike each take their share of one list."""
    ds = tiny_clips(tmp_path)
    w = clip_weights(ds)
    torch.manual_seed(0)
    single = list(weighted_sampler(w))
    shares = []
    for rank in range(2):
        torch.manual_seed(0)  # seed_everything in every process
        loader = DataLoader(ds, batch_size=2, sampler=weighted_sampler(w))
        shuffle = _is_dataloader_shuffled(loader)
        sampler = _get_distributed_sampler(
            loader, shuffle, overfit_batches=0, num_replicas=2, rank=rank
        )
        loader = _update_dataloader(loader, sampler, mode=RunningStage.TRAINING)
        sampler.set_epoch(0)
        shares.append(list(loader.sampler))
    assert [len(s) for s in shares] == [5, 5]
    assert shares[0] == single[0::2] and shares[1] == single[1::2]


# --------------------------------------------------------------------------- the data module
#: the loader of the data module tests (``folder_datamodule``)
LOADER = {"seq_len": SEQ_LEN, "batch_size": 3}


def _order(loader: DataLoader, epochs: int = 2) -> list[tuple[int, int]]:
    return [
        pair
        for _ in range(epochs)
        for batch in loader
        for pair in zip(batch["seq"].tolist(), batch["start"].tolist(), strict=True)
    ]


def test_unbalanced_loader_draws_as_before(folder_datamodule):
    dm = folder_datamodule(**LOADER, sampling={"balanced": False, "power": 0.5})
    assert dm.sampling == ClipSampling(balanced=False, power=0.5)
    torch.manual_seed(0)
    now = _order(dm.train_dataloader())
    ds = dm.train_dataloader().dataset
    torch.manual_seed(0)  # the loader as it was made before sampling existed
    before = DataLoader(ds, batch_size=3, shuffle=True, drop_last=True, num_workers=0)
    assert now == _order(before)
    torch.manual_seed(0)
    assert _order(folder_datamodule(**LOADER).train_dataloader()) == now  # default


def test_balanced_loader_uses_the_weights_and_logs_the_turn_share(folder_datamodule, caplog):
    dm = folder_datamodule(**LOADER, sampling={"balanced": True, "bin_deg": 10.0})
    with caplog.at_level("INFO", logger="steerlab.data"):
        torch.manual_seed(0)
        loader = dm.train_dataloader()
    ds = loader.dataset
    assert isinstance(loader.sampler, WeightedRandomSampler)
    np.testing.assert_allclose(loader.sampler.weights.numpy(), clip_weights(ds, 10.0, 1.0))
    balanced, uniform = draw_shares(dataset_magnitudes(ds), clip_weights(ds, 10.0, 1.0))
    (line,) = [r.getMessage() for r in caplog.records if "balanced sampling" in r.getMessage()]
    assert line == (
        "balanced sampling (bin_deg=10, power=1): clips with mean |steering| >= 5 deg get "
        f"{100 * balanced:.1f}% of the draws (uniform: {100 * uniform:.1f}%)"
    )
    # loader processes draw the same clips (the sampler runs in the training process)
    dm_jitterless = folder_datamodule(**LOADER, clip_jitter=False, sampling={"balanced": True})
    torch.manual_seed(0)
    in_process = _order(dm_jitterless.train_dataloader())
    dm_jitterless.num_workers = 1
    torch.manual_seed(0)
    assert _order(dm_jitterless.train_dataloader()) == in_process


@pytest.mark.parametrize(
    ("values", "key", "valid"),
    [
        ({"bin_deg": 0}, "data.sampling.bin_deg", "> 0"),
        ({"bin_deg": -2.5}, "data.sampling.bin_deg", "> 0"),
        ({"bin_deg": float("nan")}, "data.sampling.bin_deg", "> 0"),
        ({"power": -0.5}, "data.sampling.power", ">= 0"),
        ({"balanced": "yes"}, "data.sampling.balanced", "true or false"),
        ({"balanced": 1}, "data.sampling.balanced", "true or false"),
        ({"balance": True}, "data.sampling", "valid: balanced, bin_deg, power"),
    ],
)
def test_bad_values_name_the_key(values, key, valid, tmp_path):
    with pytest.raises(ConfigError) as err, key_scope("data"):
        SteeringDataModule(FolderSource(tmp_path), tmp_path / "cache", sampling=values)
    message = str(err.value)
    assert message.startswith(key) and valid in message and "\n" not in message
    assert err.value.keys == (key,)


def test_bad_value_on_the_command_line_is_one_line(cli):
    proc = cli("train", "debug=smoke", "data.sampling.power=-1")
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    # the datamodule is built once the run is seeded: Lightning says so first
    (line,) = [x for x in proc.stderr.splitlines() if x.startswith("steerlab: error:")]
    assert line == "steerlab: error: data.sampling.power=-1 is not valid: expected a number >= 0"


@pytest.mark.slow
def test_balanced_smoke_run_logs_its_sampling(cli, tmp_path, sim_root):
    proc = cli("train", "debug=smoke", f"dataset.root={sim_root}", "data.sampling.balanced=true")
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "balanced sampling (bin_deg=5, power=1): clips with mean |steering|" in (
        proc.stdout + proc.stderr
    )
    client = mlflow.MlflowClient(f"sqlite:///{tmp_path}/outputs/mlflow.db")
    (run,) = client.search_runs([client.get_experiment_by_name("train").experiment_id])
    assert run.info.status == "FINISHED"
    params = run.data.params
    assert params["data/sampling/balanced"] == "True"
    assert params["data/sampling/bin_deg"] == "5.0"
    assert params["data/sampling/power"] == "1.0"
