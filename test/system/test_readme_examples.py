"""Every ``ros2 service call`` of the README names a service of the node and parses.

The YAML of each call is put into the request message field by field, as ``ros2 service
call`` does (an unknown field or a value of the wrong type is an error), and a plan request
must also be one the planner accepts.
"""

from __future__ import annotations

import re
import shlex
from typing import Any

import pytest
from ros_helpers import REPO
from spejbl_gait_msgs.srv import PlanGait
from spejbl_gait_planner.options import load_gait_options
from spejbl_gait_planner.planning import resolve_half_steps, resolve_options
from spejbl_gait_planner.ros.messages import plan_request_from_message
from std_srvs.srv import Trigger
import yaml

SERVICES = {'/gait_planner/plan_gait': ('spejbl_gait_msgs/srv/PlanGait', PlanGait),
            '/gait_planner/replay': ('std_srvs/srv/Trigger', Trigger)}


def _calls() -> list[str]:
    """Return the README's ``ros2 service call`` commands, continuation lines joined."""
    text = (REPO / 'README.md').read_text()
    commands = []
    for block in re.findall(r'```bash\n(.*?)```', text, re.DOTALL):
        joined = re.sub(r'\\\n\s*', ' ', block)
        for line in joined.splitlines():
            line = line.split(' # ')[0].strip()
            if line.startswith('ros2 service call'):
                commands.append(line)
    return commands


def _fill(message: Any, values: Any, where: str) -> None:
    """Set the fields of ``message`` from a mapping (recursively), strictly."""
    assert isinstance(values, dict), f'{where}: expected a mapping, got {values!r}'
    fields = message.get_fields_and_field_types()
    for name, value in values.items():
        assert name in fields, f'{where}: no field {name!r} (fields: {sorted(fields)})'
        if isinstance(value, dict):
            _fill(getattr(message, name), value, f'{where}.{name}')
        else:
            setattr(message, name, value)  # rclpy checks the type and the range


def test_the_readme_has_service_call_examples() -> None:
    calls = _calls()
    assert len(calls) >= 6
    assert any('half_steps: 6' in call for call in calls)
    assert any('/gait_planner/replay' in call for call in calls)


@pytest.mark.parametrize('command', _calls())
def test_service_call_example_parses(command: str) -> None:
    words = shlex.split(command)
    assert words[:3] == ['ros2', 'service', 'call'] and len(words) in (5, 6), words
    service, type_name = words[3], words[4]
    assert service in SERVICES, service
    assert type_name == SERVICES[service][0]
    request = SERVICES[service][1].Request()
    if len(words) == 6:
        _fill(request, yaml.safe_load(words[5]), 'request')
    if isinstance(request, PlanGait.Request):
        plan_request = plan_request_from_message(request.request)
        resolve_options(plan_request, load_gait_options())  # raises for a refused request
        assert 1 <= resolve_half_steps(plan_request, 1) <= 100
