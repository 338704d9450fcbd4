"""The closed loop's roads driven in parallel processes (``closed_loop.workers``).

``run_closed_loop`` (``steerlab.evaluation.driving``) hands every road (one episode of one
scenario, driven by the model and the baselines) to ``drive_roads`` with the function that
drives it. With one worker, or one road, the roads are driven in order in this process. With
more, they go to a pool of that many processes (forkserver where the platform has it, else
spawn, as ``steerlab.sim.generate``'s pool: never a plain fork of a process whose threads --
torch, MLflow -- may hold locks; both re-import the caller's main module, so a script that
drives needs the ``if __name__ == "__main__":`` guard). Each worker runs torch and OpenCV on
one thread and builds its own policies once (``PolicySpec``): the model's network rebuilt from
its bytes, with the same frame contract and options, and the stateless baselines.

The results come back in the roads' order, whatever finishes first. Every road's world derives
from its seed alone, so the drives, and the report, are the same for any number of workers.
"""

from __future__ import annotations

import functools
import io
import multiprocessing as mp
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

import cv2
import torch

from steerlab.data.frame_contract import FrameContract
from steerlab.evaluation.closed_loop import ModelPolicy, Policy

Road = TypeVar("Road")
Driven = TypeVar("Driven")

#: the policies of this worker process (``_init_worker``)
_POLICIES: list[Policy] | None = None


@dataclass(frozen=True)
class PolicySpec:
    """What a worker process needs to build the parent's policies: the model's network as bytes
    (``torch.save`` of the module, read back onto the CPU), its frame contract and options, and
    the baselines themselves (stateless: ``ExpertPolicy``, ``ZeroPolicy``)."""

    net: bytes
    contract: FrameContract
    name: str
    device: str
    context: int | None
    jpeg_quality: int
    baselines: tuple[Policy, ...]

    @classmethod
    def of(cls, policies: Sequence[Policy]) -> PolicySpec:
        """The spec of ``policies``: a ``ModelPolicy`` first, then the baselines."""
        model, *baselines = policies
        if not isinstance(model, ModelPolicy):
            raise TypeError(f"the first policy must be a ModelPolicy, not {type(model).__name__}")
        buf = io.BytesIO()
        torch.save(model.net, buf)
        return cls(
            buf.getvalue(),
            model.contract,
            model.name,
            model.device,
            model.context,
            model.stream.jpeg_quality,
            tuple(baselines),
        )

    def build(self) -> list[Policy]:
        """The policies: a new ``ModelPolicy`` over a copy of the network, then the baselines."""
        # weights_only=False: these bytes are the parent process's own network, never a file
        # (a checkpoint file is opened with weights_only=True: runs.checkpoints)
        net = torch.load(io.BytesIO(self.net), map_location="cpu", weights_only=False)
        model = ModelPolicy(
            net,
            self.contract,
            name=self.name,
            device=self.device,
            context=self.context,
            jpeg_quality=self.jpeg_quality,
        )
        return [model, *self.baselines]


def drive_roads(
    work: Callable[[list[Policy], Road], Driven],
    roads: Sequence[Road],
    policies: list[Policy],
    workers: int = 1,
) -> Iterator[Driven]:
    """``work(policies, road)`` for each road, in the roads' order: in this process with
    ``policies`` (``workers`` 1, or a single road), else in ``min(workers, len(roads))``
    processes with their own copies of the policies (``PolicySpec``). ``work`` must be
    picklable (a module-level function, or a ``functools.partial`` of one) and so must the
    roads and what ``work`` returns. ``workers`` >= 1 (``closed_loop.workers``, checked by
    ``drive_options.ClosedLoopOptions``)."""
    if workers == 1 or len(roads) <= 1:
        for road in roads:
            yield work(policies, road)
        return
    method = "forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn"
    ctx = mp.get_context(method)
    if method == "forkserver":
        # the server imports torch and the drive's modules once and the workers fork from it,
        # instead of each importing them again (seconds each); ignored when it is running
        # already (the simulator's pool started it)
        work_module = getattr(work, "func", work).__module__
        ctx.set_forkserver_preload(["__main__", __name__, work_module])
    n = min(int(workers), len(roads))
    spec = PolicySpec.of(policies)
    with ctx.Pool(n, initializer=_init_worker, initargs=(spec,)) as pool:
        yield from pool.imap(functools.partial(_run, work), roads, chunksize=1)


def _init_worker(spec: PolicySpec) -> None:
    """A worker's start: one thread for torch and OpenCV (the processes are the parallelism),
    and its policies."""
    global _POLICIES
    torch.set_num_threads(1)
    cv2.setNumThreads(1)
    _POLICIES = spec.build()


def _run(work: Callable[[list[Policy], Any], Any], road: Any) -> Any:
    return work(_POLICIES, road)
