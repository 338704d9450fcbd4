"""Bytes per cached frame vs the released code's cache, on steerlab's own caches.

    python benchmarks/cache_memory.py [DIR ...]   (caches or folders of them; outputs/cache)

The released code keeps 5-channel float64 arrays at 66x200 (RGB + the two orientation maps per
frame): 5 * 66 * 200 * 8 = 528,000 bytes per frame. steerlab keeps uint8 RGB per frame and the
float32 orientation maps once per sequence (plus a float32 label per frame). Goal: >= 10x
smaller, orientation channels included. Counts what is on disk / mapped, not Python overhead.
"""

from __future__ import annotations

import sys
from pathlib import Path

from steerlab.data.cache import FrameCache

RELEASED_BYTES_PER_FRAME = 5 * 66 * 200 * 8


def main() -> None:
    roots = [Path(p) for p in sys.argv[1:]] or [Path("outputs/cache")]
    caches = []
    for root in roots:  # a cache folder, or a folder of caches
        found = [root] if (root / "index.json").is_file() else sorted(root.glob("*/index.json"))
        caches += [p if p.is_dir() else p.parent for p in found]
    if not caches:
        sys.exit("no caches found: train once (python -m steerlab.train) or pass cache folders")
    print(f"released code: {RELEASED_BYTES_PER_FRAME:,} bytes per frame (5 x 66 x 200 float64)\n")
    print(
        f"{'cache':18s} {'frames':>8s} {'seqs':>5s} {'size':>9s} {'bytes/frame':>12s} {'ratio':>7s}"
    )
    for path in caches:
        c = FrameCache.open(path)
        n = len(c.frames)
        per = c.bytes_per_frame
        h, w = c.frames.shape[2:]
        note = "" if (h, w) == (66, 200) else f"  ({w}x{h}: not comparable)"
        print(
            f"{path.name:18s} {n:8d} {len(c.sequences):5d} {per * n / 2**20:7.1f}MB "
            f"{per:12,.0f} {RELEASED_BYTES_PER_FRAME / per:6.1f}x{note}"
        )


if __name__ == "__main__":
    main()
