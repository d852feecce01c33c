"""The Foxglove layout shipped in config/: every plotted path exists in its message type."""

import json
import os
import re

from quad_smc_nn.bag.reader import message_class
from quad_smc_nn.core.cascade import telemetry_labels

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
TYPES = {'/quad/odom': 'nav_msgs/msg/Odometry',
         '/quad/reference': 'trajectory_msgs/msg/MultiDOFJointTrajectory',
         '/quad/rotor_command': 'sensor_msgs/msg/JointState',
         '/quad/controller/telemetry': 'std_msgs/msg/Float64MultiArray',
         '/quad/markers': 'visualization_msgs/msg/MarkerArray', '/quad/path': 'nav_msgs/msg/Path'}
# What a controller with adaptive gains (SMC-NN) sends, in order: stamp, then each section.
LABELS = telemetry_labels({'gains': [0.0] * 8, 'surfaces': [0.0] * 6, 'errors': [0.0] * 6,
                           'demand': [0.0] * 4, 'attitude': [0.0] * 4})


def _layout():
    with open(os.path.join(ROOT, 'config', 'foxglove_layout.json')) as f:
        return json.load(f)


def _resolve(type_name: str, fields: str):
    """Follow ``a.b[0].c`` through the message's fields; return the last field's type."""
    cls = message_class(type_name)
    kind = None
    for name, index in re.findall(r'(\w+)(\[\d+\])?', fields):
        types = cls.get_fields_and_field_types()
        assert name in types, f'{type_name}: no field {name} in {cls.__name__}'
        kind = types[name]
        assert not index or kind.startswith('sequence<') or '[' in kind, (name, kind)
        inner = re.sub(r'^sequence<(.*)>$', r'\1', kind).split('[')[0]
        if '/' in inner:
            package, leaf = inner.split('/')
            cls = message_class(f'{package}/msg/{leaf}')
    return kind


def test_every_plotted_path_is_a_field_of_its_topics_type():
    plots = {k: v for k, v in _layout()['configById'].items() if k.startswith('Plot!')}
    assert len(plots) == 4
    for panel in plots.values():
        for path in panel['paths']:
            topic = next(t for t in TYPES if path['value'].startswith(t + '.'))
            _resolve(TYPES[topic], path['value'][len(topic) + 1:])


def test_the_telemetry_plots_name_the_labels_they_show():
    config = _layout()['configById']
    shown = {k: [LABELS[int(re.search(r'data\[(\d+)\]', p['value']).group(1))]
                 for p in config[k]['paths']] for k in ('Plot!errors', 'Plot!gains')}
    assert shown == {'Plot!errors': ['e_z', 'e_x', 'e_y'],
                     'Plot!gains': ['eps_z', 'eps_phi', 'eps_theta', 'eps_psi']}


def test_the_3d_panel_shows_the_vehicle_and_its_path_in_the_world_frame():
    panel = _layout()['configById']['3D!vehicle']
    assert panel['followTf'] == 'world'
    assert set(panel['topics']) == {'/quad/markers', '/quad/path'}
    layout = json.dumps(_layout()['layout'])
    assert all(k in layout for k in _layout()['configById'])  # every panel is placed
