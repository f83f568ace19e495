"""Every ``ros2`` example of the README and docs/ works against the node as it is.

Each ``ros2 service call`` names a service of the node, and its YAML is put into the request
message field by field, as ``ros2 service call`` does (an unknown field or a value of the
wrong type is an error); a plan request must also be one the planner accepts. Each ``ros2
topic echo`` that passes a QoS flag also asks for reliable delivery: with any ``--qos-*``
flag ros2topic starts from the best-effort sensor-data profile, and a best-effort subscriber
never receives the node's latched (reliable, transient local) messages.
"""

from __future__ import annotations

from pathlib import Path
import re
import shlex
from typing import Any

import pytest
from ros_helpers import REPO
from spejbl_gait_msgs.srv import PlanGait
from spejbl_gait_planner.options import load_gait_options
from spejbl_gait_planner.planning import (resolve_half_steps, resolve_options, resolve_walk,
                                          REST_TO_REST)
from spejbl_gait_planner.ros.parameters import parameter_specs
from spejbl_gait_planner.ros.messages import plan_request_from_message
from std_srvs.srv import Trigger
import yaml

SERVICES = {'/gait_planner/plan_gait': ('spejbl_gait_msgs/srv/PlanGait', PlanGait),
            '/gait_planner/replay': ('std_srvs/srv/Trigger', Trigger),
            '/gait_walker/stop': ('std_srvs/srv/Trigger', Trigger)}
DOCUMENTS = [REPO / 'README.md', *sorted((REPO / 'docs').glob('*.md'))]


def _commands(prefix: str, documents: list[Path] | None = None) -> list[str]:
    """Return the shell commands of the documents that start with ``prefix``.

    Commands are taken from the ``bash`` blocks, continuation lines joined and comments cut.
    """
    commands = []
    for document in DOCUMENTS if documents is None else documents:
        for block in re.findall(r'```bash\n(.*?)```', document.read_text(), re.DOTALL):
            joined = re.sub(r'\\\n\s*', ' ', block)
            for line in joined.splitlines():
                line = line.split(' # ')[0].strip()
                if line.startswith(prefix):
                    commands.append(line)
    return commands


def _calls() -> list[str]:
    """Return the ``ros2 service call`` commands of the README and docs/."""
    return _commands('ros2 service call')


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
    calls = _commands('ros2 service call', [REPO / 'README.md'])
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
        specs = parameter_specs()  # the node's defaults
        walk = resolve_walk(plan_request, specs['default_walk'].default)
        assert 1 <= resolve_half_steps(plan_request, specs['default_half_steps'].default,
                                       walk) <= 100


def test_the_readme_shows_the_default_walk_and_the_cyclic_one() -> None:
    calls = _commands('ros2 service call', [REPO / 'README.md'])
    assert any(call.endswith("'{}'") for call in calls)  # every field 0: from rest to rest
    assert any('walk: cyclic' in call for call in calls)
    assert parameter_specs()['default_walk'].default == REST_TO_REST


def _qos_echoes(documents: list[Path] | None = None) -> list[str]:
    """Return the ``ros2 topic echo`` commands that pass a QoS flag."""
    return [command for command in _commands('ros2 topic echo', documents)
            if any(word.startswith('--qos-') for word in shlex.split(command))]


def test_the_readme_shows_how_to_echo_a_latched_topic() -> None:
    echoes = _qos_echoes([REPO / 'README.md'])
    assert any('--qos-durability transient_local' in echo for echo in echoes), echoes


@pytest.mark.parametrize('command', _qos_echoes())
def test_a_topic_echo_with_qos_flags_asks_for_reliable_delivery(command: str) -> None:
    words = shlex.split(command)
    assert '--qos-reliability' in words, command
    assert words[words.index('--qos-reliability') + 1] == 'reliable', command


def _publications() -> list[str]:
    """Return the ``ros2 topic pub`` commands of the README and docs/."""
    return _commands('ros2 topic pub')


def test_the_walker_doc_shows_cmd_vel_examples() -> None:
    assert len(_commands('ros2 topic pub', [REPO / 'docs' / 'walker.md'])) >= 3


@pytest.mark.parametrize('command', _publications())
def test_topic_pub_example_fills_its_message(command: str) -> None:
    from geometry_msgs.msg import Twist

    words = [w for w in shlex.split(command) if w != '--once']
    if words[3] == '-r':
        words = words[:3] + words[5:]
    assert words[:3] == ['ros2', 'topic', 'pub'] and len(words) == 6, words
    assert words[3] == '/cmd_vel' and words[4] == 'geometry_msgs/msg/Twist', words
    _fill(Twist(), yaml.safe_load(words[5]), 'message')
