"""Scenario presets of the simulator (``SimConfig.scenario``, ``dataset.sim.scenario=...``).

A scenario says what kind of road a sequence drives: its curves, lane width, speed,
obstacles, intersections, and weather. ``rural`` is the classic world of the first steerlab
versions (the default data set is unchanged by the presets); ``mixed`` draws one of the
others per sequence.

========= ============================== ======== ======= ========= ========== ===============
scenario  roads                          lanes m  speed   obstacles side roads weather
                                                  m/s     per km    per km
========= ============================== ======== ======= ========= ========== ===============
rural     straights, gentle, sharp bends 3.5      8-20    0         0          clear, overcast
highway   long straights, wide bends     3.5-3.75 20-28   0.8       0          all four
urban     short straights, tight corners 2.8-3.3  6-12    8         4          all four
obstacles rural-like roads               3.0-3.5  8-15    6         1          all four
mixed     one of the four per sequence
========= ============================== ======== ======= ========= ========== ===============
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from steerlab.sim.road import RoadProfile

WEATHERS = ("clear", "overcast", "dusk", "wet")


@dataclass(frozen=True)
class Scenario:
    """One preset (see the module table). ``speed_mps_range`` applies unless the config sets
    ``SimConfig.speed_mps_range``; weights are relative (normalised when drawn)."""

    name: str
    profile: RoadProfile
    lane_width_m_range: tuple[float, float]
    speed_mps_range: tuple[float, float]
    obstacles_per_km: float = 0.0
    obstacle_kinds: tuple[tuple[str, float], ...] = ()
    side_roads_per_km: float = 0.0
    #: None: the classic look sampler (clear or overcast); else weights of WEATHERS
    weather: tuple[float, float, float, float] | None = None
    #: probability that a sequence has dappled tree shadows on the road
    tree_shadows: float = 0.0


_ALL_KINDS = (("parked_car", 0.35), ("stalled_car", 0.25), ("road_works", 0.2), ("debris", 0.2))

SCENARIOS: dict[str, Scenario] = {
    "rural": Scenario("rural", RoadProfile(), (3.5, 3.5), (8.0, 20.0)),
    "highway": Scenario(
        "highway",
        RoadProfile(
            straight_share=0.55,
            gentle_share=0.45,
            straight_m=(150.0, 600.0),
            gentle_radius_m=(400.0, 1500.0),
            gentle_turn_deg=(5.0, 30.0),
        ),
        (3.5, 3.75),
        (20.0, 28.0),
        obstacles_per_km=0.8,
        obstacle_kinds=(("stalled_car", 0.6), ("road_works", 0.4)),
        weather=(0.4, 0.3, 0.15, 0.15),
        tree_shadows=0.2,
    ),
    "urban": Scenario(
        "urban",
        RoadProfile(
            straight_share=0.5,
            gentle_share=0.2,
            straight_m=(40.0, 150.0),
            gentle_radius_m=(80.0, 250.0),
            gentle_turn_deg=(10.0, 40.0),
            sharp_radius_m=(18.0, 35.0),
            sharp_turn_deg=(60.0, 95.0),
        ),
        (2.8, 3.3),
        (6.0, 12.0),
        obstacles_per_km=8.0,
        obstacle_kinds=(("parked_car", 0.7), ("road_works", 0.15), ("debris", 0.15)),
        side_roads_per_km=4.0,
        weather=(0.35, 0.3, 0.2, 0.15),
        tree_shadows=0.5,
    ),
    "obstacles": Scenario(
        "obstacles",
        RoadProfile(straight_share=0.5, gentle_share=0.4),
        (3.0, 3.5),
        (8.0, 15.0),
        obstacles_per_km=6.0,
        obstacle_kinds=_ALL_KINDS,
        side_roads_per_km=1.0,
        weather=(0.4, 0.3, 0.15, 0.15),
        tree_shadows=0.4,
    ),
}
#: scenario names a config may give (``mixed`` draws one of ``SCENARIOS`` per sequence)
SCENARIO_CHOICES = (*SCENARIOS, "mixed")
#: the four worlds, in the order the configs list them and the tables show them
WORLDS = ("highway", "rural", "urban", "obstacles")
MIXED = WORLDS


def pick_scenario(name: str, rng: np.random.Generator) -> Scenario:
    """The preset ``name``; for ``mixed`` one of ``MIXED`` drawn with ``rng``."""
    if name == "mixed":
        return SCENARIOS[MIXED[int(rng.integers(len(MIXED)))]]
    return SCENARIOS[name]
