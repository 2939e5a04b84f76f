"""One interface to grasp trials: a protocol registry, an engine registry, one entry point.

``simulate(target, grasps, protocol="seed", engine="pybullet", ...) -> TrialResults``

Protocols (:data:`PROTOCOLS`): what a trial does and what its outcome codes mean.

* ``seed``: the seed's annotation protocol (approach check, close, compare, lift and
  shake; :mod:`gpnet.sim.seed_protocol`).  Codes :class:`~gpnet.sim.outcomes.Outcome`,
  config :class:`~gpnet.sim.seed_protocol.SeedTrialConfig`, any gripper.  Target: a
  prepared object at a scene pose.
* ``gpnet``: GPNet's public simulator test (:mod:`gpnet.sim.gpnet_protocol`).  Codes
  :class:`~gpnet.sim.gpnet_protocol.GpnetStatus`, config
  :class:`~gpnet.sim.gpnet_protocol.GpnetProtocolConfig`, the original's gripper (the
  ``gripper`` and ``seed`` arguments do not apply).  Target: a mesh standing as it is on
  ``z = 0``, or a prepared object at a scene pose, whose posed collision parts are then
  written to a temporary OBJ and used as it is.

Engines (:data:`ENGINES`): which physics library runs a protocol.

* ``pybullet`` (the default): both protocols.
* ``mujoco``: the seed protocol (:func:`gpnet.sim.mujoco_seed.simulate_seed_mujoco`,
  imported only when it is used).  The GPNet protocol stays the exact PyBullet replica.

A new engine is one new module with a function of the protocol's engine signature plus
one line in :data:`ENGINE_FUNCTIONS`:

* seed: ``fn(prepared, scene_pose, grasps, gripper, config, seed) -> TrialResults``
  (as :func:`~gpnet.sim.seed_protocol.simulate_seed`);
* gpnet: ``fn(mesh_path, grasps, config, progress=None, gpnet_object=None) -> TrialResults``
  (as :func:`~gpnet.sim.gpnet_protocol.simulate_gpnet`).

An unknown protocol or engine, an unsupported pair, or an engine that cannot be imported is
a one-line :class:`~gpnet.errors.ConfigError` naming the choices.
"""

from __future__ import annotations

import dataclasses
import importlib
import os
import tempfile
from pathlib import Path
from typing import Any, Callable

import numpy as np

from gpnet.config import StageConfig
from gpnet.errors import ConfigError, GpnetError, InputError
from gpnet.grasp import Grasps
from gpnet.gripper import as_gripper
from gpnet.sim.gpnet_protocol import GpnetProtocolConfig, GpnetStatus
from gpnet.sim.outcomes import Outcome, OutcomeCodes, TrialResults
from gpnet.sim.seed_protocol import SeedTrialConfig


# ------------------------------------------------------------------ targets
@dataclasses.dataclass(frozen=True, eq=False)
class SimTarget:
    """What a batch of trials runs on: a prepared object at a scene pose, or a mesh as it is.

    Attributes:
        prepared: a prepared object (:func:`gpnet.objects.prepare_object`), or the path of
            a prepared object's folder, read with :func:`gpnet.objects.prepare.load_prepared`
            where the trials run (e.g. in a worker process).
        pose: ``(4, 4)`` float64 world ← object pose at rest on ``z = 0``; None with
            ``prepared``: the object's first stable pose drawn with ``stable_seed``
            (:func:`gpnet.sim.find_stable_poses`), found where the trials run.
        mesh: a mesh file standing on ``z = 0`` in its own frame (= the world frame), used
            as it is (GPNet protocol only).
        grasps_frame: ``"world"``: the grasps are in the scene's world frame; ``"object"``:
            they are in the object frame and move with ``pose`` before the trials.
        stable_seed: seeds the stable pose when ``pose`` is None.
        mesh_object: with ``mesh``, its :class:`~gpnet.sim.gpnet_object.GpnetObject` when
            already computed (runs of one mesh then skip re-reading it).
        name: the object's id, for messages.
    """

    prepared: Any = None
    pose: np.ndarray | None = None
    mesh: str | os.PathLike | None = None
    grasps_frame: str = "world"
    stable_seed: int = 0
    mesh_object: Any = None
    name: str = ""

    def __post_init__(self) -> None:
        if (self.prepared is None) == (self.mesh is None):
            raise InputError("SimTarget: give a prepared object (with a scene pose) or a mesh, not both or neither")
        if self.grasps_frame not in ("world", "object"):
            raise InputError(f"SimTarget: grasps_frame must be 'world' or 'object', got {self.grasps_frame!r}")
        if self.mesh is not None:
            if self.pose is not None or self.grasps_frame != "world":
                raise InputError("SimTarget: a mesh is used as it is (no pose, grasps in its frame)")
            object.__setattr__(self, "mesh", Path(self.mesh))
        if self.pose is not None:
            pose = np.array(self.pose, dtype=np.float64)
            if pose.shape != (4, 4) or not np.all(np.isfinite(pose)):
                raise InputError(f"SimTarget: pose must be a finite (4, 4) matrix, got shape {pose.shape}")
            pose.setflags(write=False)
            object.__setattr__(self, "pose", pose)

    @classmethod
    def scene(cls, prepared: Any, pose, name: str = "") -> "SimTarget":
        """A prepared object at ``pose`` (world ← object); grasps in the world frame."""
        return cls(prepared=prepared, pose=pose, name=name or _object_id(prepared))

    @classmethod
    def from_mesh(cls, mesh: str | os.PathLike, name: str = "") -> "SimTarget":
        """A mesh standing on ``z = 0``, used as it is; grasps in its frame."""
        return cls(mesh=mesh, name=name or Path(mesh).stem)

    @classmethod
    def at_stable_pose(cls, prepared: Any, stable_seed: int = 0, name: str = "") -> "SimTarget":
        """A prepared object (or its folder) at its first stable pose drawn with
        ``stable_seed``; grasps in the object frame, moved with it."""
        return cls(prepared=prepared, grasps_frame="object", stable_seed=stable_seed, name=name or _object_id(prepared))

    @property
    def is_mesh(self) -> bool:
        return self.mesh is not None

    def loaded(self) -> tuple[Any, np.ndarray]:
        """``(prepared object, (4, 4) pose)``: the folder read and the stable pose found if needed."""
        if self.prepared is None:
            raise InputError(f"{self.mesh}: a mesh used as it is has no prepared object or scene pose")
        prepared = self.prepared
        if isinstance(prepared, (str, os.PathLike)):
            from gpnet.objects.prepare import load_prepared

            prepared = load_prepared(prepared)
        pose = self.pose
        if pose is None:
            from gpnet.sim.stable_poses import find_stable_poses

            pose = np.asarray(find_stable_poses(prepared, 1, seed=self.stable_seed)[0], dtype=np.float64)
        return prepared, pose


def _object_id(prepared: Any) -> str:
    if isinstance(prepared, (str, os.PathLike)):
        return Path(prepared).name
    return str(getattr(prepared, "object_id", ""))


def _world_grasps(target: SimTarget, grasps: Grasps, pose: np.ndarray) -> Grasps:
    return grasps.transformed(pose) if target.grasps_frame == "object" else grasps


# ------------------------------------------------------------------ protocols
def _run_seed(fn: Callable, target: SimTarget, grasps: Grasps, config, gripper, seed, progress,
              engine_config=None) -> TrialResults:
    if target.is_mesh:
        raise InputError(f"{target.mesh}: the seed protocol needs a prepared object at a scene pose, "
                         "not a mesh used as it is")
    prepared, pose = target.loaded()
    options = {} if engine_config is None else {"engine_config": engine_config}
    result = fn(prepared, pose, _world_grasps(target, grasps, pose), as_gripper(gripper), config, seed, **options)
    if progress is not None:
        progress(len(grasps))
    return result


def _run_gpnet(fn: Callable, target: SimTarget, grasps: Grasps, config, gripper, seed, progress,
               engine_config=None) -> TrialResults:
    if target.is_mesh:
        return fn(target.mesh, grasps, config, progress=progress, gpnet_object=target.mesh_object)
    from gpnet.objects.urdf import write_posed_parts

    prepared, pose = target.loaded()
    with tempfile.TemporaryDirectory(prefix="gpnet-scene-") as tmp:
        # The GPNet protocol loads a mesh as it is, standing on z = 0: the posed collision parts.
        mesh_path = Path(tmp) / f"{prepared.object_id}.obj"
        write_posed_parts(prepared.collision_parts, pose, mesh_path)
        return fn(mesh_path, _world_grasps(target, grasps, pose), config, progress=progress)


@dataclasses.dataclass(frozen=True)
class ProtocolSpec:
    """One protocol: its outcome codes, config type and how a target reaches its engines.

    Attributes:
        name: the protocol's name (a key of :data:`PROTOCOLS`).
        outcomes: its outcome codes (a :class:`~gpnet.sim.outcomes.OutcomeCodes`; ``.label``: the name).
        success: the member meaning success.
        config_type: its config dataclass (defaults: the protocol's own).
        accepts_mesh: whether a mesh used as it is can be a target.
        run: ``run(engine_fn, target, grasps, config, gripper, seed, progress)``: calls an
            engine function of the protocol's signature (module docstring).
    """

    name: str
    outcomes: type[OutcomeCodes]
    success: OutcomeCodes
    config_type: type[StageConfig]
    accepts_mesh: bool
    run: Callable[..., TrialResults]

    @property
    def names(self) -> dict[int, str]:
        """``{code: name}`` of every outcome code."""
        return {int(o): o.label for o in self.outcomes}

    @property
    def success_code(self) -> int:
        return int(self.success)


_PROTOCOL_SPECS: dict[str, ProtocolSpec] = {
    "seed": ProtocolSpec("seed", Outcome, Outcome.SUCCESS, SeedTrialConfig, False, _run_seed),
    "gpnet": ProtocolSpec("gpnet", GpnetStatus, GpnetStatus.SUCCESS, GpnetProtocolConfig, True, _run_gpnet),
}

#: ``(engine, protocol) -> engine function``, or ``"module:function"`` imported on first use.
ENGINE_FUNCTIONS: dict[tuple[str, str], str | Callable[..., TrialResults]] = {
    ("pybullet", "seed"): "gpnet.sim.seed_protocol:simulate_seed",
    ("pybullet", "gpnet"): "gpnet.sim.gpnet_protocol:simulate_gpnet",
    ("mujoco", "seed"): "gpnet.sim.mujoco_seed:simulate_seed_mujoco",
}

#: ``engine -> its config dataclass`` (or ``"module:Class"``), for engines with modelling
#: choices of their own; an engine function then takes it as ``engine_config=``.
ENGINE_CONFIGS: dict[str, str | type[StageConfig]] = {
    "mujoco": "gpnet.sim.mjcf:MujocoModelConfig",
}

#: Protocol names, the default first.
PROTOCOLS: tuple[str, ...] = tuple(_PROTOCOL_SPECS)
#: Engine names, the default first.
ENGINES: tuple[str, ...] = tuple(dict.fromkeys(engine for engine, _ in ENGINE_FUNCTIONS))
DEFAULT_ENGINE = ENGINES[0]


def _choices(names) -> str:
    return ", ".join(names)


def protocol_spec(protocol: str) -> ProtocolSpec:
    """The registered protocol ``protocol``; a one-line :class:`ConfigError` naming the choices otherwise."""
    spec = _PROTOCOL_SPECS.get(protocol) if isinstance(protocol, str) else None
    if spec is None:
        raise ConfigError(f"unknown protocol {protocol!r} (use {_choices(_PROTOCOL_SPECS)})")
    return spec


def choice_problem(engine: str, protocol: str) -> str | None:
    """Why ``(engine, protocol)`` cannot run (one line), or None when it can (nothing imported)."""
    if protocol not in _PROTOCOL_SPECS:
        return f"unknown protocol {protocol!r} (use {_choices(_PROTOCOL_SPECS)})"
    engines = tuple(dict.fromkeys(e for e, _ in ENGINE_FUNCTIONS))
    if engine not in engines:
        return f"unknown engine {engine!r} (use {_choices(engines)})"
    if (engine, protocol) not in ENGINE_FUNCTIONS:
        runs = [p for e, p in ENGINE_FUNCTIONS if e == engine]
        on = [e for e, p in ENGINE_FUNCTIONS if p == protocol]
        return (f"the {engine} engine does not run the {protocol} protocol (it runs: {_choices(runs)}; "
                f"the {protocol} protocol runs on: {_choices(on)})")
    return None


def check_choice(engine: str, protocol: str) -> None:
    """Raise a one-line :class:`ConfigError` unless ``engine`` runs ``protocol``."""
    problem = choice_problem(engine, protocol)
    if problem is not None:
        raise ConfigError(problem)


def engine_function(engine: str, protocol: str) -> Callable[..., TrialResults]:
    """The function that runs ``protocol`` on ``engine`` (imported on first use)."""
    check_choice(engine, protocol)
    entry = ENGINE_FUNCTIONS[(engine, protocol)]
    if callable(entry):
        return entry
    module_name, _, attribute = entry.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise ConfigError(f"engine {engine!r} is not available for the {protocol} protocol "
                          f"({type(exc).__name__}: {exc})") from None
    function = getattr(module, attribute, None)
    if function is None:
        raise ConfigError(f"engine {engine!r} is not available for the {protocol} protocol "
                          f"({module_name} has no {attribute})")
    ENGINE_FUNCTIONS[(engine, protocol)] = function
    return function


def engine_config_type(engine: str) -> type[StageConfig] | None:
    """The config dataclass of ``engine``'s own modelling choices (None: it has none)."""
    entry = ENGINE_CONFIGS.get(engine)
    if entry is None or isinstance(entry, type):
        return entry
    module_name, _, attribute = entry.partition(":")
    try:
        entry = getattr(importlib.import_module(module_name), attribute)
    except (ImportError, AttributeError) as exc:
        raise ConfigError(f"engine {engine!r}: its config {ENGINE_CONFIGS[engine]} is not available ({exc})") from None
    ENGINE_CONFIGS[engine] = entry
    return entry


def check_engine_config(engine: str, engine_config: StageConfig | None) -> None:
    """A one-line :class:`ConfigError` unless ``engine_config`` is None or of ``engine``'s config type."""
    if engine_config is None:
        return
    wanted = engine_config_type(engine)
    if wanted is None:
        raise ConfigError(f"the {engine} engine takes no engine config, got {type(engine_config).__name__}")
    if not isinstance(engine_config, wanted):
        raise ConfigError(f"the {engine} engine takes a {wanted.__name__}, got {type(engine_config).__name__}")


def protocol_config(protocol: str, config: StageConfig | None = None) -> StageConfig:
    """``config``, or the protocol's default config; a :class:`ConfigError` if it is of another protocol."""
    spec = protocol_spec(protocol)
    if config is None:
        return spec.config_type()
    if not isinstance(config, spec.config_type):
        raise ConfigError(f"the {protocol} protocol takes a {spec.config_type.__name__}, got {type(config).__name__}")
    return config


# ------------------------------------------------------------------ the entry point
def simulate(target: SimTarget, grasps: Grasps, protocol: str = "seed", engine: str = DEFAULT_ENGINE,
             config: StageConfig | None = None, gripper: Any = None, seed: int = 0,
             progress: Callable[[int], None] | None = None,
             engine_config: StageConfig | None = None) -> TrialResults:
    """Run one trial per grasp of ``grasps`` on ``target`` under ``protocol`` with ``engine``.

    Args:
        target: a :class:`SimTarget` (which kinds each protocol takes: module docstring).
        grasps: ``N`` grasps (MIDPOINT centres internally), in the frame ``target`` names.
        protocol: a name in :data:`PROTOCOLS`.
        engine: a name in :data:`ENGINES` that runs ``protocol``.
        config: the protocol's config (None: its defaults).
        gripper: seed protocol: a :class:`~gpnet.gripper.GripperSpec`, a bundled name or a
            folder (None: the default gripper).
        seed: seed protocol: seeds the once-per-call shake direction.
        progress: called with the number of trials done (the GPNet protocol after each
            trial, the seed protocol once at the end).
        engine_config: the engine's own modelling choices (:data:`ENGINE_CONFIGS`, e.g.
            :class:`~gpnet.sim.mjcf.MujocoModelConfig`; None: the engine's defaults).
    Returns:
        ``TrialResults(protocol=protocol)`` with ``N`` rows in grasp order.
    """
    spec = protocol_spec(protocol)
    function = engine_function(engine, protocol)
    config = protocol_config(protocol, config)
    check_engine_config(engine, engine_config)
    if not isinstance(target, SimTarget):
        raise InputError(f"simulate: target must be a SimTarget, got {type(target).__name__}")
    if not isinstance(grasps, Grasps):
        raise InputError(f"simulate: grasps must be a gpnet.grasp.Grasps, got {type(grasps).__name__}")
    result = spec.run(function, target, grasps, config, gripper, seed, progress, engine_config)
    if not isinstance(result, TrialResults) or result.protocol != protocol or len(result) != len(grasps):
        got = (f"{len(result)} {result.protocol}-protocol results" if isinstance(result, TrialResults)
               else type(result).__name__)
        raise GpnetError(f"engine {engine!r} returned {got} for {len(grasps)} {protocol}-protocol trials")
    return result
