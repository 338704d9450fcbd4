"""steerlab's built-in driving simulator: procedural roads, a kinematic car, an expert driver
and a fast numpy renderer, writing data sets in steerlab's folder format.

Conventions (see ``steerlab.sim.road``): world frame x east, y south, headings clockwise from
+x; every signed quantity is **positive = right** (steering-wheel angle in degrees, curvature,
lateral offset, heading error). Labels are steering-WHEEL angles in degrees (see
``steerlab.sim.expert`` for exactly what the label is).

Typical use::

    from steerlab.sim import SimConfig, generate_dataset, SimWorld
    generate_dataset(SimConfig(workers=2), Path("data/sim"))   # under `if __name__ == "__main__":`
    world = SimWorld(SimConfig(), seed=3)
    img = world.observe(); state = world.step(world.expert_steering())
    SimWorld(SimConfig(scenario="obstacles"), seed=3).obstacles   # boxes the expert avoids

Scenario presets (``SimConfig.scenario``): see ``steerlab.sim.scenario``. Viewpoint
augmentation (``SimConfig.viewpoint_copies``): see ``steerlab.sim.viewpoint``.
"""

from steerlab.sim.appearance import Appearance, sample_appearance
from steerlab.sim.config import DEFAULT_CROP, SIM_VERSION, SimConfig
from steerlab.sim.expert import ExpertDriver, lookahead_m, path_following_wheel_deg
from steerlab.sim.generate import (
    generate_dataset,
    label_statistics,
    read_dataset_info,
    recommended_crop,
    simulate_sequence,
    write_simulated_sequence,
)
from steerlab.sim.render.renderer import Pose, Renderer
from steerlab.sim.rig import CameraRig, default_rig, sample_rig
from steerlab.sim.road import (
    LANE_CENTRE_M,
    CrossSection,
    Road,
    RoadField,
    RoadProfile,
    generate_road,
)
from steerlab.sim.scenario import SCENARIO_CHOICES, SCENARIOS, Scenario
from steerlab.sim.scene import Obstacle, Scene, SideRoad
from steerlab.sim.vehicle import BicycleModel, VehicleState
from steerlab.sim.viewpoint import draw_viewpoint, shifted_pose, viewpoint_frames
from steerlab.sim.world import SimWorld, WorldState, sequence_seed

__all__ = [
    "DEFAULT_CROP",
    "LANE_CENTRE_M",
    "SIM_VERSION",
    "Appearance",
    "BicycleModel",
    "CameraRig",
    "CrossSection",
    "ExpertDriver",
    "Obstacle",
    "Pose",
    "Renderer",
    "Road",
    "RoadField",
    "RoadProfile",
    "SCENARIOS",
    "SCENARIO_CHOICES",
    "Scenario",
    "Scene",
    "SideRoad",
    "SimConfig",
    "SimWorld",
    "VehicleState",
    "WorldState",
    "default_rig",
    "draw_viewpoint",
    "generate_dataset",
    "generate_road",
    "label_statistics",
    "lookahead_m",
    "path_following_wheel_deg",
    "read_dataset_info",
    "recommended_crop",
    "sample_appearance",
    "sample_rig",
    "sequence_seed",
    "shifted_pose",
    "simulate_sequence",
    "viewpoint_frames",
    "write_simulated_sequence",
]
