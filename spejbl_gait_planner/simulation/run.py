"""Walk a planned gait in MuJoCo: N half steps under feedforward torque plus joint PD.

The planned half step is chained by the leg exchange E (:mod:`~spejbl_gait_planner.walk.chain`).
At every time step the joints receive the planned torque plus a PD on the planned joint
positions and velocities, clipped at the torque limits::

    tau = clip(tau_plan(t) + Kp (q_plan(t) - q) + Kd (dq_plan(t) - dq), -tau_max, tau_max)

The robot starts on the right foot in the planned initial state (the free pelvis gets the
velocity that keeps the stance foot at rest). World frame: the walk frame of
:mod:`~spejbl_gait_planner.walk.chain` (the initial right sole frame, REP 103, ground z = 0).

Reported (all SI, angles in radians and degrees): whether and when the robot fell, the
distance walked against the planned one, lateral and heading drift at the end, the largest
joint tracking error, the fraction of time a torque saturates, the peak normal force after
each impact as a multiple of the body weight, the largest torso (pelvis) roll and pitch, and
the slip of the stance foot.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
import json
import math
from pathlib import Path
import threading
from typing import Any

import mujoco
import numpy as np

from spejbl_gait_planner.robot.config import load_robot_config
from spejbl_gait_planner.errors import Cancelled, ConfigError
from spejbl_gait_planner.gait.half_step import build_half_step, HalfStep
from spejbl_gait_planner.robot.model import build_robot_model, RobotModel
from spejbl_gait_planner.simulation.controller import control_step, roll_pitch_yaw
from spejbl_gait_planner.simulation.mujoco_model import (build_mujoco_biped, ContactSettings,
                                                         foot_normal_forces, place_on_ground)
from spejbl_gait_planner.gait.parameters import GaitParameters, PARAMETER_COUNT
from spejbl_gait_planner.solve.solver import GaitSolution
from spejbl_gait_planner.walk.chain import check_half_steps, walk_at_times


@dataclass(frozen=True)
class SimulationSettings:
    """Controller, contact and fall-detection settings (defaults: the ones that walk).

    Attributes:
        kp: joint position gain [N m/rad].
        kd: joint velocity gain [N m s/rad].
        contact: MuJoCo contact and integration settings.
        fall_height_fraction: the robot has fallen when the pelvis is lower than this
            fraction of its lowest planned height [1].
        fall_tilt: ... or when the pelvis z axis tilts more than this from vertical [rad].
        impact_window: the impact peak is the largest normal force on the landing foot in
            [k Ts - impact_window / 2, k Ts + impact_window] [s].
        slip_settle: the stance-foot slip is measured from this long after the half step's
            start [s] (the landing transient is over).
        force_average: normal forces are reported as moving averages over this time [s]:
            MuJoCo's solver shares the load of a flat sole among its four corner contacts
            differently from one step to the next, which makes the raw total jump for
            single steps.
    """

    kp: float = 20.0
    kd: float = 0.4
    contact: ContactSettings = field(default_factory=ContactSettings)
    fall_height_fraction: float = 0.6
    fall_tilt: float = math.radians(45.0)
    impact_window: float = 0.05
    slip_settle: float = 0.01
    force_average: float = 0.001

    def fallen(self, pelvis: np.ndarray, lowest_height: float, qpos: np.ndarray) -> bool:
        """Return whether the robot fell.

        It fell when the pelvis (4x4, world) is below ``fall_height_fraction`` of its lowest
        planned height [m] or tilted past ``fall_tilt`` [rad], or when the state is not finite.
        """
        tilt = math.acos(min(1.0, max(-1.0, pelvis[2, 2])))
        return bool(pelvis[2, 3] < self.fall_height_fraction * lowest_height
                    or tilt > self.fall_tilt or not np.all(np.isfinite(qpos)))

    def validate(self) -> None:
        """Raise ConfigError naming the first invalid setting."""
        for name in ("kp", "kd", "fall_height_fraction", "fall_tilt", "impact_window",
                     "slip_settle", "force_average"):
            value = getattr(self, name)
            if (isinstance(value, bool) or not isinstance(value, (int, float))
                    or not math.isfinite(value) or value < 0.0):
                raise ConfigError(f"simulation.{name}", value, "must be a finite number >= 0")
        if not 0.0 < self.fall_height_fraction < 1.0:
            raise ConfigError("simulation.fall_height_fraction", self.fall_height_fraction,
                              "must lie in (0, 1)")
        self.contact.validate()


@dataclass
class SimulationTrace:
    """Time series of one simulation (M samples after each step, plus the initial state).

    Attributes:
        times: (M,) [s].
        pelvis: (M, 4, 4) simulated pelvis poses; pelvis_plan: the planned ones.
        q, q_plan: (M, 12) simulated and planned joint positions [rad].
        torque: (M, 12) applied (clipped) torques [N m]; saturated: (M,) any joint clipped.
        normal_force: (M, 2) ground normal force on the right and left sole [N], moving
            average over ``force_average`` (see :class:`SimulationSettings`).
        normal_force_plan: (M,) planned normal force on the planned stance sole [N].
        soles: (M, 2, 3) positions of the right and left sole frames [m].
        stance_sole_plan: (M, 3) planned position of the stance sole frame [m].
        stance: (M,) 0 when the right foot is the planned stance foot, 1 for the left.
    """

    times: np.ndarray
    pelvis: np.ndarray
    pelvis_plan: np.ndarray
    q: np.ndarray
    q_plan: np.ndarray
    torque: np.ndarray
    saturated: np.ndarray
    normal_force: np.ndarray
    normal_force_plan: np.ndarray
    soles: np.ndarray
    stance_sole_plan: np.ndarray
    stance: np.ndarray


@dataclass
class SimulationResult:
    """Verdict and figures of merit of a simulated walk (see the module docstring).

    Attributes:
        walked: the robot did not fall during the ``steps`` half steps.
        metrics: JSON-ready numbers (SI units; ``*_deg`` in degrees).
        settings: the settings used.
        trace: the time series.
    """

    walked: bool
    metrics: dict[str, Any]
    settings: SimulationSettings
    trace: SimulationTrace

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary: verdict, metrics and settings."""
        return {"walked": self.walked, **self.metrics, "settings": asdict(self.settings)}


def _pose(data: mujoco.MjData, body: int) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, :3] = data.xmat[body].reshape(3, 3)
    pose[:3, 3] = data.xpos[body]
    return pose


def simulate_half_step(robot: RobotModel, half_step: HalfStep, urdf: str, steps: int,
                       settings: SimulationSettings | None = None,
                       cancel: threading.Event | None = None) -> SimulationResult:
    """Simulate ``steps`` half steps of the planned gait in MuJoCo.

    Args:
        robot: the internal model the plan was made with.
        half_step: the planned (right-stance) half step.
        urdf: URDF text of the same robot, with the sole collision boxes.
        steps: number of half steps, >= 1.
        settings: controller, contact and fall settings (default: SimulationSettings()).
        cancel: checked before every time step; when set, the simulation stops.

    Raises:
        ConfigError: invalid settings, or a URDF whose mass differs from the robot's.
        ValueError: invalid ``steps``.
        Cancelled: ``cancel`` was set.
    """
    settings = settings if settings is not None else SimulationSettings()
    settings.validate()
    steps = check_half_steps(steps)
    biped = build_mujoco_biped(urdf, robot, settings.contact)
    model = biped.model
    data = mujoco.MjData(model)
    timestep = model.opt.timestep
    count = int(round(steps * half_step.duration / timestep))
    times = np.arange(count + 1) * timestep
    plan = walk_at_times(robot, half_step, steps, np.minimum(times, steps * half_step.duration))
    place_on_ground(biped, data, plan.pelvis[0], plan.position[0], plan.velocity[0], stance=0)
    lowest_pelvis = float(plan.pelvis[:, 2, 3].min())

    pelvis = np.empty((count + 1, 4, 4))
    q = np.empty((count + 1, 12))
    torque = np.zeros((count + 1, 12))
    saturated = np.zeros(count + 1, bool)
    normal = np.zeros((count + 1, 2))
    soles = np.empty((count + 1, 2, 3))
    limit = biped.torque_limit
    qpos_index, dof_index = biped.qpos_index, biped.dof_index
    fell_at = None

    def record(i: int) -> None:
        pelvis[i] = _pose(data, biped.pelvis_body)
        q[i] = data.qpos[qpos_index]
        normal[i] = foot_normal_forces(biped, data)
        soles[i] = data.xpos[list(biped.sole_bodies)]

    record(0)
    last = count
    for i in range(count):
        if cancel is not None and cancel.is_set():
            raise Cancelled(f"simulation cancelled at {times[i]:.3f} s")
        torque[i], saturated[i] = control_step(
            model, data, qpos_index, dof_index, plan.effort[i], plan.position[i],
            plan.velocity[i], settings.kp, settings.kd, limit)
        record(i + 1)
        if settings.fallen(pelvis[i + 1], lowest_pelvis, data.qpos):
            fell_at = float(times[i + 1])
            last = i + 1
            break
    window = max(1, int(round(settings.force_average / timestep)))
    kernel = np.ones(window) / window
    normal = np.column_stack([np.convolve(normal[:last + 1, side], kernel, mode="same")
                              for side in range(2)])
    torque[last] = torque[last - 1]
    saturated[last] = saturated[last - 1]
    keep = slice(0, last + 1)
    trace = SimulationTrace(
        times=times[keep], pelvis=pelvis[keep], pelvis_plan=plan.pelvis[keep], q=q[keep],
        q_plan=plan.position[keep], torque=torque[keep], saturated=saturated[keep],
        normal_force=normal[keep], normal_force_plan=plan.normal_force[keep],
        soles=soles[keep], stance_sole_plan=plan.stance_sole[keep, :3, 3],
        stance=plan.half_step_index[keep] % 2)
    metrics = walk_metrics(trace, robot, half_step, steps, settings, fell_at)
    return SimulationResult(walked=fell_at is None, metrics=metrics, settings=settings,
                            trace=trace)


#: A sole touches down when its normal force first exceeds this fraction of the weight [1].
TOUCHDOWN_FORCE_FRACTION = 0.01


def touchdown_times(trace: SimulationTrace, duration: float, steps: int,
                    weight: float) -> list[float | None]:
    """Return the simulated touchdown of the landing sole at each impact k Ts, 0 < k < steps.

    The touchdown is the first sample in [(k - 1/2) Ts, (k + 1/2) Ts] where the landing
    sole's normal force exceeds TOUCHDOWN_FORCE_FRACTION of the weight [s]; None where the
    trace ends first or the sole never lands in that window. The forces of the trace are
    moving averages (``force_average``), which may show a touchdown up to half of that early.
    """
    found: list[float | None] = []
    for k in range(1, steps):
        window = ((trace.times >= (k - 0.5) * duration) & (trace.times <= (k + 0.5) * duration))
        landing = 1 if k % 2 == 1 else 0  # the left sole lands after a right-stance half step
        loaded = np.flatnonzero(window & (trace.normal_force[:, landing]
                                          > TOUCHDOWN_FORCE_FRACTION * weight))
        found.append(float(trace.times[loaded[0]]) if loaded.size else None)
    return found


def walk_metrics(trace: SimulationTrace, robot: RobotModel, half_step: HalfStep, steps: int,
                 settings: SimulationSettings, fell_at: float | None) -> dict[str, Any]:
    """Figures of merit of a simulated walk (see the module docstring), JSON-ready."""
    duration = half_step.duration
    weight = robot.weight
    start, end = trace.pelvis[0, :2, 3], trace.pelvis[-1, :2, 3]
    plan_start, plan_end = trace.pelvis_plan[0, :2, 3], trace.pelvis_plan[-1, :2, 3]
    walked = float(np.linalg.norm(end - start))
    planned = float(np.linalg.norm(plan_end - plan_start))
    direction = (plan_end - plan_start) / max(planned, 1e-12)
    offset = end - plan_end
    lateral = float(direction[0] * offset[1] - direction[1] * offset[0])
    angles = roll_pitch_yaw(trace.pelvis[:, :3, :3])
    plan_angles = roll_pitch_yaw(trace.pelvis_plan[:, :3, :3])
    heading = float((angles[-1, 2] - plan_angles[-1, 2] + math.pi) % (2 * math.pi) - math.pi)
    error = np.abs(trace.q - trace.q_plan)
    worst = np.unravel_index(int(np.argmax(error)), error.shape)
    impacts = []
    for k in range(1, steps):
        moment = k * duration
        window = ((trace.times >= moment - 0.5 * settings.impact_window)
                  & (trace.times <= moment + settings.impact_window))
        if not window.any():
            break
        landing = (k - 1) % 2 == 0  # left foot lands after a right-stance half step
        impacts.append(float(trace.normal_force[window, 1 if landing else 0].max()) / weight)
    slips = []
    for k in range(steps):
        window = ((trace.times >= k * duration + settings.slip_settle)
                  & (trace.times < (k + 1) * duration))
        if not window.any():
            break
        sole = trace.soles[window, k % 2, :2]
        slips.append(float(np.linalg.norm(sole - sole[0], axis=1).max()))
    touchdowns = touchdown_times(trace, duration, steps, weight)
    return {
        "steps": steps,
        "fell": fell_at is not None,
        "fell_at_s": fell_at,
        "simulated_time_s": float(trace.times[-1]),
        "half_steps_completed": int(min(steps, math.floor(trace.times[-1] / duration + 1e-9))),
        "distance_m": walked,
        "planned_distance_m": planned,
        "distance_error_fraction": walked / planned - 1.0 if planned > 0 else None,
        "lateral_drift_m": lateral,
        "heading_drift_deg": math.degrees(heading),
        "max_tracking_error_rad": float(error[worst]),
        "max_tracking_error_joint": int(worst[1]) + 1,
        "max_tracking_error_time_s": float(trace.times[worst[0]]),
        "torque_saturation_fraction": float(trace.saturated[:-1].mean())
        if trace.saturated.size > 1 else 0.0,
        "impact_peak_body_weights": impacts,
        "max_impact_peak_body_weights": max(impacts) if impacts else None,
        "max_torso_roll_deg": math.degrees(float(np.abs(angles[:, 0]).max())),
        "max_torso_pitch_deg": math.degrees(float(np.abs(angles[:, 1]).max())),
        "planned_max_torso_roll_deg": math.degrees(float(np.abs(plan_angles[:, 0]).max())),
        "planned_max_torso_pitch_deg": math.degrees(float(np.abs(plan_angles[:, 1]).max())),
        "max_foot_slip_m": max(slips) if slips else 0.0,
        "touchdown_times_s": touchdowns,
        "touchdown_offsets_s": [None if t is None else t - (k + 1) * duration
                                for k, t in enumerate(touchdowns)],
        "step_duration_s": duration,
        "planned_step_length_m": half_step.step_length,
        "contact_friction": (settings.contact.friction if settings.contact.friction is not None
                             else robot.config.friction_coefficient),
        "body_weight_N": weight,
        "armature_kg_m2": (settings.contact.armature if settings.contact.armature is not None
                           else robot.limits.armature.tolist()),
    }


def half_step_from_summary(robot: RobotModel, summary: dict[str, Any]) -> HalfStep:
    """Rebuild the planned half step from a plan's ``summary.json`` contents.

    Raises:
        ConfigError: the summary holds no parameters or step duration.
    """
    parameters = summary.get("parameters")
    duration = summary.get("step_duration")
    if not isinstance(parameters, list) or len(parameters) not in (PARAMETER_COUNT,
                                                                   PARAMETER_COUNT + 1):
        raise ConfigError("summary.json parameters", parameters,
                          f"must be a list of {PARAMETER_COUNT} numbers, or "
                          f"{PARAMETER_COUNT + 1} with Ts last (a solved plan)")
    if not isinstance(duration, (int, float)) or not duration > 0:
        raise ConfigError("summary.json step_duration", duration, "must be a number > 0")
    if len(parameters) > PARAMETER_COUNT and not math.isclose(
            parameters[-1], duration, rel_tol=1e-9):
        raise ConfigError("summary.json parameters", parameters[-1],
                          f"the last parameter (Ts) differs from step_duration {duration}")
    return build_half_step(robot, GaitParameters.from_vector(
        np.array(parameters[:PARAMETER_COUNT], float)), float(duration))


def simulate_solution(solution: GaitSolution, steps: int,
                      settings: SimulationSettings | None = None,
                      cancel: threading.Event | None = None) -> SimulationResult:
    """Simulate ``steps`` half steps of a solution in memory (its robot's URDF, sole boxes).

    ``cancel`` is checked before every time step (see :func:`simulate_half_step`).
    """
    from spejbl_gait_planner.robot.urdf_export import robot_to_urdf

    return simulate_half_step(solution.robot, solution.half_step,
                              robot_to_urdf(solution.robot), steps, settings, cancel)


def simulate_plan(plan_dir: str | Path, steps: int, robot: RobotModel | None = None,
                  settings: SimulationSettings | None = None,
                  out_dir: str | Path | None = None, figures: bool = True
                  ) -> SimulationResult:
    """Simulate the plan in ``plan_dir`` (summary.json + robot.urdf of ``spejbl-gait plan``).

    Writes ``simulation.json`` and, unless ``figures`` is false, ``figures/*.png`` into
    ``out_dir`` (default: ``plan_dir/simulation``). ``robot`` is the model the plan was made
    with (default: the packaged SPEJBL robot file).

    Raises:
        ConfigError: missing or unreadable plan files, invalid settings.
    """
    plan_dir = Path(plan_dir)
    try:
        summary = json.loads((plan_dir / "summary.json").read_text(encoding="utf-8"))
        urdf = (plan_dir / "robot.urdf").read_text(encoding="utf-8")
    except (OSError, ValueError) as error:
        raise ConfigError("plan_dir", str(plan_dir), f"is not a plan directory: {error}") \
            from error
    if not isinstance(summary, dict):
        raise ConfigError("summary.json", summary, "must be a JSON object")
    if robot is None:
        robot = build_robot_model(load_robot_config())
    half_step = half_step_from_summary(robot, summary)
    result = simulate_half_step(robot, half_step, urdf, steps, settings)
    out = Path(out_dir) if out_dir is not None else plan_dir / "simulation"
    write_simulation(result, out, figures)
    return result


def write_simulation(result: SimulationResult, out: Path, figures: bool = True) -> None:
    """Write ``simulation.json`` (atomically) and the figures into ``out``."""
    from spejbl_gait_planner.walk.results import summary_json, write_atomic

    out.mkdir(parents=True, exist_ok=True)
    write_atomic(out / "simulation.json", summary_json(result.to_dict()))
    if figures:
        from spejbl_gait_planner.simulation.figures import plot_simulation
        plot_simulation(result, out / "figures")


__all__ = ["SimulationResult", "SimulationSettings", "SimulationTrace",
           "half_step_from_summary", "simulate_half_step", "simulate_plan",
           "simulate_solution", "touchdown_times", "walk_metrics", "write_simulation"]
