"""
The suite's two tiers, one folder each (docs/reliability.md, "The whole test suite").

- ``test/unit/``: the fast tier, run after each edit (``./run_tests.sh test/unit``):
  pure tests of the library, the messages' wire format, the bags' format and the
  linters. No ROS context and no process but ``git`` (``test/unit/conftest.py`` fails a
  test that starts one).
- ``test/graph/``: real nodes in real processes over real DDS, the commands end to end,
  the pools, Ray, colcon.

The helpers (``graph_harness``, ``bag_harness``, ``domains``, ...) sit here, beside this
file, which puts this folder on the import path of both tiers.
"""

import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
if HERE not in sys.path:
    sys.path.insert(0, HERE)
