"""
The live view's rules (live_view_node, docs/live.md): where it listens, what it forwards.

:func:`listen_address` reads ``[HOST:]PORT`` and says whether the host is loopback;
:class:`Decimator` passes at most ``rate`` messages per second of sim time per topic to
the viewers (the bag gets every one: the recorder reads apart); :func:`parameter_name`
and :func:`split_parameter` name a node's parameter for the viewer as foxglove_bridge
does (``/node.parameter``).
"""

import ipaddress
from typing import Dict, NamedTuple, Optional, Tuple

LOOPBACK = '127.0.0.1'
NO_AUTHENTICATION = ('live view: serving on {host}, which is not loopback: the Foxglove '
                     'WebSocket protocol has no authentication, anyone who reaches the port '
                     "sees the flight and can set the nodes' parameters (docs/security.md: "
                     'an SSH tunnel instead)')


class Address(NamedTuple):
    """Where the live view listens."""

    host: str
    port: int

    @property
    def loopback(self) -> bool:
        """Return whether only this machine can reach it."""
        return is_loopback(self.host)

    def url(self, port: Optional[int] = None) -> str:
        """Return the ws:// URL a Foxglove client connects to (``port``: the one bound)."""
        host = f'[{self.host}]' if ':' in self.host else self.host
        return f'ws://{host}:{self.port if port is None else port}'


def is_loopback(host: str) -> bool:
    """Return whether ``host`` (an address or 'localhost') is this machine's loopback."""
    if host == 'localhost':
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def listen_address(text: str) -> Address:
    """
    Parse ``[HOST:]PORT`` (IPv6 in brackets: ``[::1]:8765``); raise ValueError in one line.

    The host defaults to 127.0.0.1; it is an IP address or ``localhost`` (a name would
    be resolved to who knows which interface). Port 0 takes a free port.
    """
    host, port = LOOPBACK, text
    if text.startswith('['):
        inside, _, rest = text[1:].partition(']')
        host, port = inside, rest[1:] if rest.startswith(':') else ''
    elif ':' in text:
        host, _, port = text.rpartition(':')
    if host != 'localhost':
        try:
            ipaddress.ip_address(host)
        except ValueError:
            raise ValueError(f'{text!r}: the host is an IP address or localhost, got '
                             f'{host!r}') from None
    try:
        number = int(port)
    except ValueError:
        raise ValueError(f'{text!r}: the port is a number, e.g. 8765 or 127.0.0.1:8765'
                         ) from None
    if not 0 <= number <= 65535:
        raise ValueError(f'{text!r}: the port is 0-65535 (0: any free port), got {number}')
    return Address(host, number)


class Decimator:
    """
    At most ``rate`` messages per second of sim time per topic go to the viewers.

    A topic's first message goes; then one whose time is at least a period after the
    last one sent; a time that went back (a new flight) goes and starts again. ``rate``
    0: every message.
    """

    def __init__(self, rate: float):
        self.period_ns = round(1e9 / rate) if rate > 0 else 0
        self.sent: Dict[str, int] = {}
        self.dropped: Dict[str, int] = {}

    def due(self, topic: str, t_ns: int) -> bool:
        """Return whether the message of ``topic`` at sim time ``t_ns`` goes to the viewers."""
        last = self.sent.get(topic)
        if last is None or t_ns < last or t_ns - last >= self.period_ns:
            self.sent[topic] = t_ns
            return True
        self.dropped[topic] = self.dropped.get(topic, 0) + 1
        return False


def parameter_name(node: str, name: str) -> str:
    """Return the viewer's name of parameter ``name`` of ``node``: ``/node.name``."""
    return f'/{node.lstrip("/")}.{name}'


def split_parameter(full: str) -> Tuple[str, str]:
    """Return (node, parameter) of a viewer's name; ValueError if it names no node."""
    node, dot, name = full.lstrip('/').partition('.')
    if not (full.startswith('/') and node and dot and name):
        raise ValueError(f'{full!r} is not /NODE.PARAMETER')
    return node, name
