"""Flatten decoded messages into columns (``quad_bag export``: CSV and NPZ)."""

from typing import Dict


def _is_time(value) -> bool:
    cls = type(value)
    return cls.__module__.startswith('builtin_interfaces.') and cls.__name__ in ('Time',
                                                                                 'Duration')


def flatten_message(msg, prefix: str = '') -> Dict[str, object]:
    """
    Flatten an rclpy message to {column: value}.

    Nested fields are joined with '.' (``pose.pose.position.x``), array items get an
    index (``pose.covariance[0]``, ``points[0].transforms[0].translation.x``), and
    builtin_interfaces Time and Duration become float seconds (``header.stamp``).
    """
    columns: Dict[str, object] = {}

    def visit(value, name):
        if _is_time(value):
            columns[name] = value.sec + value.nanosec * 1e-9
        elif hasattr(value, 'get_fields_and_field_types'):
            for field in value.get_fields_and_field_types():
                visit(getattr(value, field), f'{name}.{field}' if name else field)
        elif isinstance(value, (str, bool, int, float)):
            columns[name] = value
        elif hasattr(value, '__len__'):
            for index, item in enumerate(value):
                visit(item, f'{name}[{index}]')
        else:
            columns[name] = value.item() if hasattr(value, 'item') else value

    visit(msg, prefix)
    return columns
