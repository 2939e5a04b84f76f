"""Physics in pybullet: worlds, stable poses, grasp trials (seed protocol, GPNet protocol)."""

from gpnet.sim.outcomes import Outcome, TrialResults
from gpnet.sim.world import World
from gpnet.sim.gripper_body import GripperBody
from gpnet.sim.stable_poses import (
    StablePoseConfig,
    StablePoseError,
    find_stable_poses,
    read_stable_poses,
    write_stable_poses,
)
from gpnet.sim.seed_protocol import SeedTrialConfig, SeedTrialRunner, simulate_seed
from gpnet.sim.gpnet_object import GpnetObject, load_gpnet_object
from gpnet.sim.gpnet_protocol import GpnetProtocolConfig, GpnetStatus, GpnetTrialResults, GpnetWorld, simulate_gpnet

__all__ = [
    "GpnetObject",
    "GpnetProtocolConfig",
    "GpnetStatus",
    "GpnetTrialResults",
    "GpnetWorld",
    "GripperBody",
    "Outcome",
    "SeedTrialConfig",
    "SeedTrialRunner",
    "StablePoseConfig",
    "StablePoseError",
    "TrialResults",
    "World",
    "find_stable_poses",
    "load_gpnet_object",
    "read_stable_poses",
    "simulate_gpnet",
    "simulate_seed",
    "write_stable_poses",
]
