"""Physics: worlds, stable poses, grasp trials behind one interface (protocols × engines).

:func:`simulate` runs a batch of trials of a protocol (``seed`` or ``gpnet``) with an engine
(``pybullet``, or ``mujoco`` for the seed protocol) and returns :class:`TrialResults`;
:func:`run_batches` runs many batches over a process pool (see :mod:`gpnet.sim.engines`
and :mod:`gpnet.sim.runner`).
"""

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
from gpnet.sim.gpnet_protocol import GpnetProtocolConfig, GpnetStatus, GpnetWorld, simulate_gpnet
from gpnet.sim.engines import (
    DEFAULT_ENGINE,
    ENGINE_CONFIGS,
    ENGINES,
    PROTOCOLS,
    ProtocolSpec,
    SimTarget,
    check_choice,
    engine_config_type,
    engine_function,
    protocol_spec,
    simulate,
)
from gpnet.sim.runner import TrialBatch, run_batches

__all__ = [
    "DEFAULT_ENGINE",
    "ENGINE_CONFIGS",
    "ENGINES",
    "GpnetObject",
    "GpnetProtocolConfig",
    "GpnetStatus",
    "GpnetWorld",
    "GripperBody",
    "Outcome",
    "PROTOCOLS",
    "ProtocolSpec",
    "SeedTrialConfig",
    "SeedTrialRunner",
    "SimTarget",
    "StablePoseConfig",
    "StablePoseError",
    "TrialBatch",
    "TrialResults",
    "World",
    "check_choice",
    "engine_config_type",
    "engine_function",
    "find_stable_poses",
    "load_gpnet_object",
    "protocol_spec",
    "read_stable_poses",
    "run_batches",
    "simulate",
    "simulate_gpnet",
    "simulate_seed",
    "write_stable_poses",
]
