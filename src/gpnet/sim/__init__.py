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
