"""MuJoCo model of the biped from its URDF: free-floating pelvis, ground plane, sole boxes.

The URDF (:mod:`~spejbl_gait_planner.robot.urdf_export`) gives the links, joints, inertials and
the two sole ``<collision>`` boxes; this module adds what a URDF cannot say: a free joint on
the root link ``pelvis``, a ground plane z = 0, the friction and soft-contact parameters of
the sole-ground contacts, the rotor inertias (armature) of the joints and the time step.
World frame: REP 103 (x forward, y left, z up), gravity along -z.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import mujoco
import numpy as np

from spejbl_gait_planner.errors import ConfigError
from spejbl_gait_planner.robot.model import JOINT_NAMES, RobotModel

#: Names of the MuJoCo objects this module adds or names.
FREE_JOINT_NAME = "floating_base"
GROUND_GEOM_NAME = "ground"
SOLE_BODIES = ("r_sole", "l_sole")
FOOT_BODIES = ("r_foot", "l_foot")
SOLE_GEOM_NAMES = ("r_sole_box", "l_sole_box")


@dataclass(frozen=True)
class ContactSettings:
    """Sole-ground contact and integration settings of the MuJoCo model.

    Attributes:
        friction: Coulomb coefficient mu [1] of the sole-ground contact, or None for the
            robot file's value.
        time_constant: MuJoCo soft-contact time constant (solref[0]) [s].
        damping_ratio: soft-contact damping ratio (solref[1]) [1].
        timestep: integration step [s].
        armature: rotor inertia [kg m^2] for every joint, or None for the robot file's
            per-joint values.
    """

    friction: float | None = None
    time_constant: float = 0.005
    damping_ratio: float = 1.0
    timestep: float = 0.00025
    armature: float | None = None

    def validate(self) -> None:
        """Raise ConfigError naming the first invalid setting."""
        for name in ("friction", "time_constant", "damping_ratio", "timestep", "armature"):
            value = getattr(self, name)
            if value is None and name in ("friction", "armature"):
                continue
            if (isinstance(value, bool) or not isinstance(value, (int, float))
                    or not math.isfinite(value) or value < 0.0
                    or (value == 0.0 and name != "armature")):
                raise ConfigError(f"simulation.{name}", value,
                                  "must be a finite number > 0" + (" (or >= 0)" if name ==
                                                                   "armature" else ""))
        if self.time_constant < 2.0 * self.timestep:
            raise ConfigError("simulation.time_constant", self.time_constant,
                              f"must be >= 2 x timestep = {2.0 * self.timestep:g} s (MuJoCo's "
                              "soft contact is unstable below)")


@dataclass(frozen=True)
class MujocoBiped:
    """A compiled MuJoCo model of the biped and where its joints live.

    Attributes:
        model: the compiled ``mujoco.MjModel``.
        qpos_index, dof_index: (12,) addresses of q1..q12 in ``qpos`` and ``qvel``.
        pelvis_body, sole_bodies, foot_bodies: body ids (soles and feet: right, left).
        sole_geoms: geom ids of the right and left sole boxes.
        ground_geom: geom id of the ground plane.
        torque_limit: (12,) |torque| limits [N m] in q1..q12 order.
    """

    model: mujoco.MjModel
    qpos_index: np.ndarray
    dof_index: np.ndarray
    pelvis_body: int
    sole_bodies: tuple[int, int]
    foot_bodies: tuple[int, int]
    sole_geoms: tuple[int, int]
    ground_geom: int
    torque_limit: np.ndarray

    @property
    def total_mass(self) -> float:
        """Mass of the MuJoCo model [kg]."""
        return float(self.model.body_subtreemass[0])


def build_mujoco_biped(urdf: str, robot: RobotModel, settings: ContactSettings) -> MujocoBiped:
    """Compile the URDF text with a free joint, a ground plane and the contact settings.

    Args:
        urdf: URDF document of the biped (``robot.urdf_export.robot_to_urdf``).
        robot: the internal model (limits, armature, friction, gravity).
        settings: contact and integration settings.

    Raises:
        ConfigError: invalid settings, a URDF without the two sole collision boxes or the
            12 joints, or one whose mass differs from the robot's.
    """
    settings.validate()
    spec = mujoco.MjSpec.from_string(urdf)
    spec.compiler.fusestatic = False  # keep the r_sole / l_sole frames as bodies
    spec.option.timestep = settings.timestep
    spec.option.gravity = [0.0, 0.0, -robot.config.gravity]
    friction = (settings.friction if settings.friction is not None
                else robot.config.friction_coefficient)
    solref = [settings.time_constant, settings.damping_ratio]
    spec.body("pelvis").add_freejoint(name=FREE_JOINT_NAME)
    spec.worldbody.add_geom(name=GROUND_GEOM_NAME, type=mujoco.mjtGeom.mjGEOM_PLANE,
                            size=[10.0, 10.0, 0.1], friction=[friction, 0.005, 0.0001],
                            solref=solref)
    for foot, name in zip(FOOT_BODIES, SOLE_GEOM_NAMES):
        boxes = [geom for geom in spec.body(foot).geoms
                 if geom.type == mujoco.mjtGeom.mjGEOM_BOX]
        if len(boxes) != 1:
            raise ConfigError("urdf", foot, f"needs exactly one <collision> box, found "
                                            f"{len(boxes)}")
        boxes[0].name = name
        boxes[0].friction = [friction, 0.005, 0.0001]
        boxes[0].solref = solref
    armature = (np.full(12, settings.armature) if settings.armature is not None
                else robot.limits.armature)
    for k, name in enumerate(JOINT_NAMES):
        joint = spec.joint(name)
        if joint is None:
            raise ConfigError("urdf", name, "joint missing")
        joint.armature = float(armature[k])
    model = spec.compile()
    biped = MujocoBiped(
        model=model,
        qpos_index=np.array([model.joint(name).qposadr[0] for name in JOINT_NAMES]),
        dof_index=np.array([model.joint(name).dofadr[0] for name in JOINT_NAMES]),
        pelvis_body=model.body("pelvis").id,
        sole_bodies=tuple(model.body(name).id for name in SOLE_BODIES),
        foot_bodies=tuple(model.body(name).id for name in FOOT_BODIES),
        sole_geoms=tuple(model.geom(name).id for name in SOLE_GEOM_NAMES),
        ground_geom=model.geom(GROUND_GEOM_NAME).id,
        torque_limit=robot.limits.torque.copy())
    if abs(biped.total_mass - robot.total_mass) > 1e-6 * robot.total_mass:
        raise ConfigError("urdf", f"{biped.total_mass:.6f} kg",
                          f"the URDF's mass differs from the robot file's "
                          f"{robot.total_mass:.6f} kg (made with another robot file?)")
    return biped


def place_on_ground(biped: MujocoBiped, data: mujoco.MjData, pelvis: np.ndarray,
                    q: np.ndarray, dq: np.ndarray, stance: int) -> None:
    """Set the state: pelvis pose, joints, and a base velocity that keeps a foot at rest.

    Args:
        biped: the model.
        data: its data (``qpos``, ``qvel`` are overwritten; forward kinematics run).
        pelvis: 4x4 pose of the pelvis in the world frame [m].
        q: joint positions [rad] (12,) in q1..q12 order.
        dq: joint velocities [rad/s] (12,) in q1..q12 order.
        stance: 0 for the right foot, 1 for the left foot: its spatial velocity is zero.
    """
    model = biped.model
    data.qpos[:3] = pelvis[:3, 3]
    quaternion = np.empty(4)
    mujoco.mju_mat2Quat(quaternion, np.ascontiguousarray(pelvis[:3, :3]).ravel())
    data.qpos[3:7] = quaternion
    data.qpos[biped.qpos_index] = q
    data.qvel[:] = 0.0
    data.qvel[biped.dof_index] = dq
    mujoco.mj_forward(model, data)
    linear, angular = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    mujoco.mj_jacBody(model, data, linear, angular, biped.foot_bodies[stance])
    jacobian = np.vstack([linear, angular])
    # the free joint's six dofs come first
    data.qvel[:6] = np.linalg.solve(jacobian[:, :6], -jacobian[:, biped.dof_index] @ dq)
    mujoco.mj_forward(model, data)


def foot_normal_forces(biped: MujocoBiped, data: mujoco.MjData) -> np.ndarray:
    """Return the ground's normal forces [N] on the right and left sole (2,)."""
    forces = np.zeros(2)
    wrench = np.zeros(6)
    right, left = biped.sole_geoms
    for i in range(data.ncon):
        contact = data.contact[i]
        geoms = (contact.geom1, contact.geom2)
        if biped.ground_geom not in geoms:
            continue
        side = 0 if right in geoms else 1 if left in geoms else None
        if side is None:
            continue
        mujoco.mj_contactForce(biped.model, data, i, wrench)
        forces[side] += wrench[0]
    return forces
