"""MJCF (MuJoCo's model format) for a seed-protocol scene, generated from gpnet's own data.

Nothing here is hand-written per gripper or per object: the gripper comes from its folder
(:class:`~gpnet.gripper.GripperSpec` and the URDF it names, parsed by
:func:`parse_gripper_urdf`), the object from its prepared folder (convex collision parts,
mass, COM, inertia tensor, friction coefficients).  The scene (:func:`seed_scene_xml`) is:

* the support plane ``z = 0``;
* the object as a free body at its scene pose, one ``mesh`` geom per convex part (MuJoCo
  collides a mesh through its convex hull, and the parts are convex already), its inertial
  given explicitly (``mass``, ``com``, ``fullinertia`` about the COM in object axes, as in
  its URDF);
* the gripper as a free body whose base link frame is the gripper frame of
  :mod:`gpnet.grasp`, with one ``slide`` joint per finger (q = 0 open, growing while
  closing, the URDF's axis and limits), carried by a ``weld`` to a mocap body that the
  trial moves (the counterpart of pybullet's fixed constraint in
  :class:`~gpnet.sim.gripper_body.GripperBody`; a mocap body of its own would move the
  fingers without a velocity, so the object would be pushed by penetration recovery
  instead of friction), gravity compensated (``gravcomp``) like a carried arm;
* the fingers coupled by a joint equality (``q_left = q_right``, the rigid gear train of a
  real parallel jaw; pybullet's replica projects onto the same constraint after each step)
  and driven by one integrated-velocity servo each (a position target that moves at the
  gripper's ``closing_speed``), force-limited to its ``closing_force``.

Friction: MuJoCo combines two geoms' coefficients by taking the larger one unless one geom
has a higher ``priority``, whose coefficients are then used as they are.  Bullet multiplies
them, and gpnet's plane and gripper links carry lateral friction 1 and no spinning or
rolling friction so that the object's own coefficients are the effective ones there
(:mod:`gpnet.sim.world`).  Here the object's geoms get ``priority="1"`` and the object's
``(friction, spinning_friction, rolling_friction)``, so every contact of the object uses
exactly the coefficients Bullet's product gives (lateral ``f``; spinning and rolling
``s · 1 + f · 0 = s``).  ``condim`` selects which of them act (see :class:`MujocoModelConfig`).

Lengths in metres, masses in kg, the world frame +Z up.
"""

from __future__ import annotations

import dataclasses
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np

from gpnet.config import StageConfig, require, require_positive
from gpnet.errors import ConfigError
from gpnet.grasp.frames import matrix_to_quaternion
from gpnet.gripper import GripperSpec

#: geom groups (for viewers): 0 the plane, 1 the object, 2 the gripper
_OBJECT_GROUP, _GRIPPER_GROUP = 1, 2


@dataclasses.dataclass(frozen=True)
class MujocoModelConfig(StageConfig):
    """MuJoCo-specific modelling choices of the seed-protocol scene (not protocol parameters).

    Attributes:
        time_step: MuJoCo's physics step (s); 0 takes the protocol's ``time_step`` (the
            PyBullet trial's).  MuJoCo's implicit integrator stays stable at a longer step
            than Bullet's, and every phase of the protocol keeps its duration in seconds.
        condim: contact dimensionality of the object's geoms: 3 (sliding friction only),
            4 (+ torsional, the counterpart of Bullet's spinning friction) or 6 (+ rolling).
        torsional_scale: factor on the object's spinning friction for MuJoCo's torsional
            coefficient (condim >= 4).
        integrator: MuJoCo integrator name (``implicitfast`` is stable with the stiff
            finger servos at pybullet's time step).
        cone: friction cone, ``elliptic`` or ``pyramidal``.
        solver_iterations: the constraint solver's iteration cap (Newton converges in few).
        solver_tolerance: the solver's early-termination tolerance.
        contact_solref: ``(timeconst, dampratio)`` of contacts (soft-constraint model).
        contact_solimp: ``(dmin, dmax, width)`` impedance of contacts (near 1: harder).
        refsafe: keep MuJoCo's guard that raises a ``timeconst`` below twice the time step.
        weld_solref: ``(timeconst, dampratio)`` of the weld that carries the gripper.
        servo_lag: the finger servos' position lag (m) at which they push with the full
            ``closing_force`` (their stiffness is ``closing_force / servo_lag``).  Each finger is
            an integrated-velocity servo: its target moves at ``closing_speed`` towards the
            closed limit and the finger follows it, force-limited, like PyBullet's velocity
            motor (which pushes with its force limit whenever it is held back).
        servo_dampratio: damping of the finger servos relative to critical (integrated
            implicitly by ``implicitfast``).
        max_hull_vertices: cap on the vertices of each convex part's hull that MuJoCo
            collides (``maxhullvert``; 0 keeps them all): MuJoCo's convex collision costs grow
            with the hull's size.
        multiccd: several contact points per convex pair (a flat pad on a flat face gets a
            patch of contacts instead of one point).
    """

    time_step: float = 1.0 / 120.0
    condim: int = 4
    torsional_scale: float = 1.0
    integrator: str = "implicitfast"
    cone: str = "elliptic"
    solver_iterations: int = 50
    solver_tolerance: float = 1e-8
    contact_solref: tuple[float, float] = (0.01, 1.0)
    contact_solimp: tuple[float, float, float] = (0.99, 0.999, 0.001)
    refsafe: bool = True
    weld_solref: tuple[float, float] = (0.01, 1.0)
    servo_lag: float = 0.002
    servo_dampratio: float = 1.0
    multiccd: bool = True
    max_hull_vertices: int = 0

    def validate(self) -> None:
        owner = "MujocoModelConfig"
        require(0 <= self.time_step <= 0.02, owner, f"time_step must be in [0, 0.02] s (0: the protocol's), got {self.time_step!r}")
        require(self.condim in (3, 4, 6), owner, f"condim must be 3, 4 or 6, got {self.condim!r}")
        require(self.integrator in ("Euler", "implicit", "implicitfast", "RK4"), owner,
                f"integrator must be Euler, implicit, implicitfast or RK4, got {self.integrator!r}")
        require(self.cone in ("elliptic", "pyramidal"), owner, f"cone must be elliptic or pyramidal, got {self.cone!r}")
        require(isinstance(self.solver_iterations, int) and self.solver_iterations >= 1, owner,
                f"solver_iterations must be an integer >= 1, got {self.solver_iterations!r}")
        for name in ("contact_solref", "weld_solref"):
            value = getattr(self, name)
            require(len(value) == 2 and all(float(v) > 0 for v in value), owner,
                    f"{name} must be two positive numbers, got {value!r}")
        require(self.torsional_scale >= 0, owner, f"torsional_scale must be >= 0, got {self.torsional_scale!r}")
        require_positive(owner, servo_lag=self.servo_lag, servo_dampratio=self.servo_dampratio)
        require(isinstance(self.multiccd, bool), owner, "multiccd must be true or false")
        require(isinstance(self.max_hull_vertices, int) and (self.max_hull_vertices == 0 or self.max_hull_vertices >= 4),
                owner, f"max_hull_vertices must be 0 (all) or an integer >= 4, got {self.max_hull_vertices!r}")


# ------------------------------------------------------------------ the gripper's URDF
@dataclasses.dataclass(frozen=True)
class UrdfBox:
    """A collision box of a link: full ``size`` (3,) and its pose ``(4, 4)`` in the link frame."""

    size: tuple[float, float, float]
    pose: np.ndarray


@dataclasses.dataclass(frozen=True)
class UrdfLink:
    name: str
    mass: float
    inertial_pose: np.ndarray  # (4, 4) link ← inertial frame
    inertia: np.ndarray  # (3, 3) kg m^2 about the COM, inertial-frame axes
    boxes: tuple[UrdfBox, ...]


@dataclasses.dataclass(frozen=True)
class UrdfSlide:
    """A prismatic joint: ``origin`` ``(4, 4)`` parent ← child frame at q = 0, unit ``axis``
    (3,) in the child frame, limits ``(lower, upper)`` (m)."""

    name: str
    parent: str
    child: str
    origin: np.ndarray
    axis: np.ndarray
    limits: tuple[float, float]


@dataclasses.dataclass(frozen=True)
class GripperModel:
    """A parsed gripper URDF: the base link, and one prismatic finger joint per finger."""

    base: UrdfLink
    fingers: tuple[tuple[UrdfSlide, UrdfLink], ...]


def _floats(text: str | None, count: int, default: float = 0.0) -> np.ndarray:
    if text is None:
        return np.full(count, default)
    values = np.array([float(v) for v in text.split()], dtype=np.float64)
    if values.shape != (count,):
        raise ValueError(f"expected {count} numbers, got {text!r}")
    return values


def _origin(element: ET.Element | None) -> np.ndarray:
    """``(4, 4)`` pose of a URDF ``<origin xyz rpy>`` (rpy: roll, pitch, yaw about the fixed
    X, Y, Z axes, i.e. ``R = Rz(yaw) Ry(pitch) Rx(roll)``)."""
    from scipy.spatial.transform import Rotation

    pose = np.eye(4)
    if element is None:
        return pose
    pose[:3, :3] = Rotation.from_euler("xyz", _floats(element.get("rpy"), 3)).as_matrix()
    pose[:3, 3] = _floats(element.get("xyz"), 3)
    return pose


def _link(element: ET.Element) -> UrdfLink:
    inertial = element.find("inertial")
    mass, pose, inertia = 0.0, np.eye(4), np.zeros((3, 3))
    if inertial is not None:
        mass = float(inertial.find("mass").get("value"))
        pose = _origin(inertial.find("origin"))
        i = inertial.find("inertia")
        ixx, ixy, ixz, iyy, iyz, izz = (float(i.get(k, 0.0)) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"))
        inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    boxes = []
    for collision in element.findall("collision"):
        geometry = collision.find("geometry")
        box = geometry.find("box") if geometry is not None else None
        if box is None:
            raise ConfigError(f"link {element.get('name')!r}: only <box> collision geometry can be converted to MJCF")
        boxes.append(UrdfBox(tuple(float(v) for v in _floats(box.get("size"), 3)), _origin(collision.find("origin"))))
    return UrdfLink(element.get("name"), mass, pose, inertia, tuple(boxes))


def parse_gripper_urdf(spec: GripperSpec) -> GripperModel:
    """The gripper's URDF as a base link plus its two finger slides, in ``finger_joints``
    order (the contract of :mod:`gpnet.sim.gripper_body`: prismatic joints on the base)."""
    path = spec.urdf_path
    try:
        root = ET.parse(path).getroot()
        links = {e.get("name"): _link(e) for e in root.findall("link")}
        joints = {}
        for e in root.findall("joint"):
            limit = e.find("limit")
            joints[e.get("name")] = (e.get("type"), e.find("parent").get("link"), e.find("child").get("link"),
                                     _origin(e.find("origin")), _floats(e.find("axis").get("xyz") if e.find("axis") is not None
                                                                        else None, 3, 0.0),
                                     (float(limit.get("lower", 0.0)), float(limit.get("upper", 0.0))) if limit is not None
                                     else (0.0, 0.0))
    except (ET.ParseError, AttributeError, TypeError, ValueError) as exc:
        raise ConfigError(f"gripper {spec.name!r}: cannot read {path} ({exc})") from None
    children = {j[2] for j in joints.values()}
    bases = [name for name in links if name not in children]
    if len(bases) != 1:
        raise ConfigError(f"gripper {spec.name!r}: {path} must have exactly one root link, found {bases}")
    fingers = []
    for name in spec.finger_joints:
        if name not in joints:
            raise ConfigError(f"gripper {spec.name!r}: URDF has no joint {name!r}")
        kind, parent, child, origin, axis, limits = joints[name]
        if kind != "prismatic" or parent != bases[0]:
            raise ConfigError(f"gripper {spec.name!r}: finger joint {name!r} must be prismatic on the base link")
        norm = np.linalg.norm(axis)
        if not norm > 0:
            raise ConfigError(f"gripper {spec.name!r}: finger joint {name!r} has no axis")
        fingers.append((UrdfSlide(name, parent, child, origin, axis / norm, limits), links[child]))
    extra = sorted(set(joints) - set(spec.finger_joints))
    if extra:
        raise ConfigError(f"gripper {spec.name!r}: joints {extra} cannot be converted to MJCF (only the two fingers)")
    return GripperModel(links[bases[0]], tuple(fingers))


# ------------------------------------------------------------------ XML writing
def _vec(values) -> str:
    return " ".join(f"{float(v):.10g}" for v in np.asarray(values, dtype=np.float64).reshape(-1))


def _pose_attrs(pose: np.ndarray) -> dict[str, str]:
    return {"pos": _vec(pose[:3, 3]), "quat": _vec(matrix_to_quaternion(pose[:3, :3]))}


def _inertial(parent: ET.Element, mass: float, pose: np.ndarray, inertia: np.ndarray) -> None:
    """``inertia`` (3, 3) about the COM in the axes of ``pose`` (link ← inertial frame)."""
    rotated = pose[:3, :3] @ inertia @ pose[:3, :3].T  # to the link's axes
    ET.SubElement(parent, "inertial", pos=_vec(pose[:3, 3]), mass=f"{max(mass, 1e-6):.10g}",
                  fullinertia=_vec([rotated[0, 0], rotated[1, 1], rotated[2, 2], rotated[0, 1], rotated[0, 2],
                                    rotated[1, 2]]))


def _boxes(parent: ET.Element, link: UrdfLink, prefix: str) -> None:
    for k, box in enumerate(link.boxes):
        ET.SubElement(parent, "geom", name=f"{prefix}_{k}", type="box", size=_vec(0.5 * np.asarray(box.size)),
                      group=str(_GRIPPER_GROUP), friction="1 0 0", **_pose_attrs(box.pose))


#: names the trial reads back from the compiled model
OBJECT_BODY, GRIPPER_BODY, TARGET_BODY = "object", "gripper", "gripper_target"
FINGER_BODIES = ("finger_0", "finger_1")


def seed_scene_xml(prepared: Any, scene_pose, gripper: GripperSpec, time_step: float,
                   model: MujocoModelConfig | None = None, gravity: float = 9.81) -> str:
    """MJCF text of the seed-protocol scene (module docstring): plane, the prepared object at
    ``scene_pose`` ``(4, 4)`` world ← object, and the gripper parked high above.

    Args:
        prepared: a prepared object (``collision_parts``, ``mass``, ``com``, ``inertia``,
            ``friction``, ``spinning_friction``, ``rolling_friction``).
        scene_pose: ``(4, 4)`` world ← object frame.
        gripper: the gripper description (its URDF is converted).
        time_step: physics step (s).
        model: MuJoCo modelling choices.
        gravity: m/s² along −Z.
    """
    model = model or MujocoModelConfig()
    scene_pose = np.asarray(scene_pose, dtype=np.float64)
    root = ET.Element("mujoco", model=f"gpnet-seed-{prepared.object_id}")
    ET.SubElement(root, "compiler", angle="radian", autolimits="true")
    option = ET.SubElement(root, "option", timestep=f"{time_step:.10g}", gravity=f"0 0 {-gravity:.10g}",
                           integrator=model.integrator, cone=model.cone, iterations=str(model.solver_iterations),
                           tolerance=f"{model.solver_tolerance:.10g}")
    flags = {}
    if not model.multiccd:  # on by default in MuJoCo 4
        flags["multiccd"] = "disable"
    if not model.refsafe:
        flags["refsafe"] = "disable"
    if flags:
        ET.SubElement(option, "flag", **flags)
    ET.SubElement(root, "size", memory="8M")
    ET.SubElement(ET.SubElement(root, "default"), "geom", solref=_vec(model.contact_solref),
                  solimp=_vec(model.contact_solimp))
    asset = ET.SubElement(root, "asset")
    world = ET.SubElement(root, "worldbody")
    ET.SubElement(world, "geom", name="plane", type="plane", size="0 0 1", friction="1 0 0", group="0")

    # the object: a free body at its scene pose, one convex mesh per collision part
    body = ET.SubElement(world, "body", name=OBJECT_BODY, **_pose_attrs(scene_pose))
    ET.SubElement(body, "freejoint", name="object_free")
    _inertial(body, float(prepared.mass), _translation(prepared.com), np.asarray(prepared.inertia, dtype=np.float64))
    friction = _vec([prepared.friction, model.torsional_scale * prepared.spinning_friction, prepared.rolling_friction])
    for k, part in enumerate(prepared.collision_parts):
        hull = {"maxhullvert": str(model.max_hull_vertices)} if model.max_hull_vertices else {}
        ET.SubElement(asset, "mesh", name=f"part_{k}", vertex=_vec(part.vertices), **hull)
        ET.SubElement(body, "geom", name=f"object_{k}", type="mesh", mesh=f"part_{k}", friction=friction,
                      priority="1", condim=str(model.condim), group=str(_OBJECT_GROUP), contype="1", conaffinity="1",
                      mass="0")

    # the gripper: free base welded to a mocap target, one slide per finger
    parsed = parse_gripper_urdf(gripper)
    parked = {"pos": "0 0 10", "quat": "1 0 0 0"}
    ET.SubElement(world, "body", name=TARGET_BODY, mocap="true", **parked)
    base = ET.SubElement(world, "body", name=GRIPPER_BODY, gravcomp="1", **parked)
    ET.SubElement(base, "freejoint", name="gripper_free")
    _inertial(base, parsed.base.mass, parsed.base.inertial_pose, parsed.base.inertia)
    _boxes(base, parsed.base, "palm")
    actuators = ET.SubElement(root, "actuator")
    for k, (slide, link) in enumerate(parsed.fingers):
        finger = ET.SubElement(base, "body", name=FINGER_BODIES[k], gravcomp="1", **_pose_attrs(slide.origin))
        ET.SubElement(finger, "joint", name=f"finger_{k}_slide", type="slide", axis=_vec(slide.axis),
                      range=_vec(slide.limits), limited="true")
        _inertial(finger, link.mass, link.inertial_pose, link.inertia)
        _boxes(finger, link, f"finger_{k}")
        ET.SubElement(actuators, "intvelocity", name=f"finger_{k}_servo", joint=f"finger_{k}_slide",
                      kp=f"{gripper.closing_force / model.servo_lag:.10g}", dampratio=f"{model.servo_dampratio:.10g}",
                      actrange=_vec(slide.limits), forcerange=_vec([-gripper.closing_force, gripper.closing_force]))
    equality = ET.SubElement(root, "equality")
    ET.SubElement(equality, "weld", name="carry", body1=TARGET_BODY, body2=GRIPPER_BODY, solref=_vec(model.weld_solref))
    ET.SubElement(equality, "joint", name="gear", joint1="finger_0_slide", joint2="finger_1_slide", polycoef="0 1 0 0 0")
    # the gripper never collides with itself (pybullet ignores a multibody's own links too)
    contact = ET.SubElement(root, "contact")
    for a in [GRIPPER_BODY, *FINGER_BODIES]:
        for b in [GRIPPER_BODY, *FINGER_BODIES]:
            if a < b:
                ET.SubElement(contact, "exclude", body1=a, body2=b)
    return ET.tostring(root, encoding="unicode")


def _translation(point) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, 3] = np.asarray(point, dtype=np.float64)
    return pose


def write_scene_xml(path: str | Path, xml: str) -> None:
    """Save a scene (for MuJoCo's viewer: ``python -m mujoco.viewer --mjcf PATH``)."""
    from gpnet.io.atomic import atomic_write_text

    atomic_write_text(path, xml)
