"""A plugin that fails to import (for the tests: it must not break the others)."""

raise ImportError('quad_fixture_broken needs a module that is not installed')
