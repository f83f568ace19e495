"""The planned odometry: heading change, and a twist that integrates to the pose."""

import numpy as np
import pinocchio as pin

from spejbl_gait_planner.robot.frames import yaw_of


def test_the_heading_change_equals_the_applied_turn_rate_integral(scripted):
    walker = scripted.walker
    phases = walker.phases
    times = np.arange(phases[0].start, phases[-1].end + 0.5, 0.04)
    yaw = np.unwrap([yaw_of(walker.odometry(t).pose[:3, :3]) for t in times])
    applied = sum(p.applied.wz * p.placement.duration for p in phases)
    assert applied > 0.5
    assert abs((yaw[-1] - yaw[0]) - applied) <= 0.05 * applied


def test_the_twist_is_the_pelvis_velocity_in_the_pelvis_frame(scripted):
    walker = scripted.walker
    step = 1e-3
    checked = 0
    for planned in walker.phases[1:-1]:
        if planned.placement.duration < 10 * step:
            continue
        middle = planned.start + 0.5 * planned.placement.duration
        odometry = walker.odometry(middle)
        before, after = walker.odometry(middle - step), walker.odometry(middle + step)
        moved = pin.log6(np.linalg.inv(before.pose) @ after.pose).vector / (2 * step)
        twist = np.concatenate([odometry.linear, odometry.angular])
        assert np.abs(moved - twist).max() <= 1e-3 * max(1.0, np.abs(twist).max()), planned.name
        checked += 1
    assert checked > 10


def test_standing_odometry_is_still_and_continuous(scripted):
    walker = scripted.walker
    first, last = walker.phases[0], walker.phases[-1]
    before = walker.odometry(first.start - 1.0)
    np.testing.assert_allclose(before.pose, walker.odometry(first.start).pose, atol=1e-12)
    after = walker.odometry(last.end + 5.0)
    np.testing.assert_allclose(after.pose, walker.odometry(last.end - 1e-6).pose, atol=1e-9)
    assert not after.linear.any() and not after.angular.any()
    assert abs(before.pose[2, 3] - after.pose[2, 3]) <= 1e-9  # the same standing height
