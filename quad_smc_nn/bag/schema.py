"""
What a bag stores about a topic, as rosbag2 (Jazzy) writes it: schemas and QoS.

A bag is a directory holding ``<name>_0.mcap`` and ``metadata.yaml``, as
``ros2 bag record -s mcap`` leaves it. Each schema is named ``pkg/msg/Type``,
encoding ``ros2msg``, with the text rosbag2_cpp's ``LocalMessageDefinitionSource``
builds; each channel's ``offered_qos_profiles`` holds every key ``rosbags`` requires.
"""

import os
import re
from typing import Dict, List, Tuple

from ament_index_python.packages import get_package_share_directory
import yaml

ROS_DISTRO = 'jazzy'
# rosbag2's metadata version in Jazzy (offered_qos_profiles as a YAML list).
METADATA_VERSION = 9
METADATA_FILE = 'metadata.yaml'
DELIMITER = '=' * 80
# rosbag2_cpp's MSG_FIELD_TYPE_REGEX: the first token of each line (before an optional
# array suffix and whitespace) is a field or constant type.
_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
_PRIMITIVES = frozenset((
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
    'int32', 'uint32', 'int64', 'uint64', 'string'))
_NAME = r'[a-zA-Z][a-zA-Z0-9_]*'
_TYPE_NAME = re.compile(rf'^({_NAME})/(?:({_NAME})/)?({_NAME})$')
# rmw's infinite duration, as rmw_time_t {sec, nsec}.
INFINITE_NS = 9223372036854775807


class BagError(Exception):
    """A bag cannot be written or read (the message is one line for the user)."""


def split_type_name(type_name: str) -> Tuple[str, str, str]:
    """Split 'pkg/Type' or 'pkg/msg/Type' into (package, namespace, type)."""
    match = _TYPE_NAME.match(type_name)
    if not match:
        raise BagError(f'invalid message type name {type_name!r}')
    package, namespace, name = match.groups()
    return package, namespace or 'msg', name


def _msg_text(type_name: str) -> str:
    package, namespace, name = split_type_name(type_name)
    try:
        share = get_package_share_directory(package)
    except (LookupError, ValueError) as exc:
        raise BagError(f'no installed package {package!r} for {type_name} '
                       f'(is AMENT_PREFIX_PATH set?): {exc}') from None
    path = os.path.join(share, namespace, name + '.msg')
    try:
        with open(path, encoding='utf-8', newline='') as stream:
            return stream.read()
    except OSError:
        raise BagError(f'no .msg file for {type_name} at {path}') from None


def msg_dependencies(text: str, package: str) -> List[str]:
    """
    Return the non-primitive field types of a .msg text, as rosbag2 finds them.

    Unqualified names are taken to be in ``package``; the result is sorted and
    unique (rosbag2 keeps them in a std::set).
    """
    found = set()
    for match in _FIELD_TYPE.finditer(text):
        field_type = match.group(1)
        if field_type in _PRIMITIVES:
            continue
        found.add(field_type if '/' in field_type else f'{package}/{field_type}')
    return sorted(found)


def message_definition(type_name: str) -> str:
    """
    Return the ``ros2msg`` schema text of a type, as rosbag2 (Jazzy) stores it.

    The type's own .msg text as installed, then for each dependency, depth first and
    each once: a newline, a line of 80 '=', a line 'MSG: pkg/Type', and that type's
    text (rosbag2_cpp LocalMessageDefinitionSource::get_full_text).
    """
    seen = set()

    def append(name: str, depth: int) -> str:
        if depth <= 0:
            raise BagError(f'max recursion depth resolving the definition of {type_name}')
        text = _msg_text(name)
        result = text
        for dependency in msg_dependencies(text, split_type_name(name)[0]):
            if dependency not in seen:
                seen.add(dependency)
                result += f'\n{DELIMITER}\nMSG: {dependency}\n' + append(dependency, depth - 1)
        return result

    return append(type_name, 50)


def _duration(nanoseconds: int) -> Dict[str, int]:
    return {'sec': nanoseconds // 1_000_000_000, 'nsec': nanoseconds % 1_000_000_000}


def _policy(value, default: str) -> str:
    """Return a QoS policy as rmw's string ('reliable', 'keep_last', ...)."""
    if isinstance(value, str):
        return value
    name = getattr(value, 'name', None)
    return name.lower() if name else default


def qos_profile_dict(qos=None) -> Dict:
    """
    Return one QoS profile in rosbag2's Jazzy (metadata version 9) form.

    ``qos`` is an rclpy QoSProfile (duck-typed: enums with a name, durations with
    ``nanoseconds``), or None for rosbag2's default offer (reliable, volatile, keep
    last 10, infinite durations). Every key rosbags requires is present.
    """
    if qos is None:
        return {'history': 'keep_last', 'depth': 10, 'reliability': 'reliable',
                'durability': 'volatile', 'deadline': _duration(INFINITE_NS),
                'lifespan': _duration(INFINITE_NS), 'liveliness': 'automatic',
                'liveliness_lease_duration': _duration(INFINITE_NS),
                'avoid_ros_namespace_conventions': False}
    return {
        'history': _policy(qos.history, 'unknown'),
        'depth': int(qos.depth),
        'reliability': _policy(qos.reliability, 'unknown'),
        'durability': _policy(qos.durability, 'unknown'),
        'deadline': _duration(int(qos.deadline.nanoseconds)),
        'lifespan': _duration(int(qos.lifespan.nanoseconds)),
        'liveliness': _policy(qos.liveliness, 'unknown'),
        'liveliness_lease_duration': _duration(int(qos.liveliness_lease_duration.nanoseconds)),
        'avoid_ros_namespace_conventions': bool(qos.avoid_ros_namespace_conventions),
    }


def dump_yaml(data) -> str:
    """Return YAML as rosbag2 writes its metadata (block style, keys in order)."""
    return yaml.safe_dump(data, default_flow_style=False, sort_keys=False)
