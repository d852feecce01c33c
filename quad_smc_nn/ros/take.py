"""
Readers no executor spins, and a take with the publisher's GID (rcl, through ctypes).

rclpy 7.1.6 hands a message's info without ``publisher_gid``, which the rmw layer
does fill in (``rmw_message_info_t``). This calls ``rcl_take_serialized_message`` of
the rcl that rclpy itself loaded, on a subscription no executor spins, and returns
the CDR bytes, the writer's GID (the ``endpoint_gid`` the ROS graph lists for that
publisher) and its sample number. The message-info buffer is allocated with spare
room beyond the Jazzy layout, and :func:`available` says whether the call works here
(checked once against a live publisher by the caller).
"""

import ctypes
import ctypes.util
import os
import sys
from typing import Optional, Tuple

GID_SIZE = 16  # RMW_GID_STORAGE_SIZE of Jazzy; the graph's endpoint_gid has as many bytes
RET_OK, RET_TAKE_FAILED = 0, 401  # RCL_RET_OK, RCL_RET_SUBSCRIPTION_TAKE_FAILED


class _Allocator(ctypes.Structure):
    _fields_ = [('allocate', ctypes.c_void_p), ('deallocate', ctypes.c_void_p),
                ('reallocate', ctypes.c_void_p), ('zero_allocate', ctypes.c_void_p),
                ('state', ctypes.c_void_p)]


class _Bytes(ctypes.Structure):  # rcutils_uint8_array_t (rcl_serialized_message_t)
    _fields_ = [('buffer', ctypes.POINTER(ctypes.c_uint8)), ('buffer_length', ctypes.c_size_t),
                ('buffer_capacity', ctypes.c_size_t), ('allocator', _Allocator)]


class _Gid(ctypes.Structure):  # rmw_gid_t
    _fields_ = [('implementation_identifier', ctypes.c_char_p),
                ('data', ctypes.c_uint8 * GID_SIZE)]


class _Info(ctypes.Structure):  # rmw_message_info_t, and room to spare
    _fields_ = [('source_timestamp', ctypes.c_int64), ('received_timestamp', ctypes.c_int64),
                ('publication_sequence_number', ctypes.c_uint64),
                ('reception_sequence_number', ctypes.c_uint64), ('publisher_gid', _Gid),
                ('from_intra_process', ctypes.c_bool), ('spare', ctypes.c_uint8 * 64)]


def _library(name: str):
    """Return the shared library rclpy uses (next to it in a venv, else by name)."""
    for folder in (os.path.join(sys.prefix, 'lib'), *os.environ.get(
            'LD_LIBRARY_PATH', '').split(os.pathsep)):
        path = os.path.join(folder, f'lib{name}.so')
        if folder and os.path.isfile(path):
            return ctypes.CDLL(path)
    found = ctypes.util.find_library(name)
    if found is None:
        raise OSError(f'lib{name}.so not found')
    return ctypes.CDLL(found)


_API = None


def _api():
    global _API
    if _API is None:
        rcl, rcutils = _library('rcl'), _library('rcutils')
        rcl.rcl_take_serialized_message.restype = ctypes.c_int
        rcl.rcl_take_serialized_message.argtypes = [
            ctypes.c_void_p, ctypes.POINTER(_Bytes), ctypes.POINTER(_Info), ctypes.c_void_p]
        rcutils.rcutils_get_default_allocator.restype = _Allocator
        rcutils.rcutils_uint8_array_init.restype = ctypes.c_int
        rcutils.rcutils_uint8_array_init.argtypes = [ctypes.POINTER(_Bytes), ctypes.c_size_t,
                                                     ctypes.POINTER(_Allocator)]
        rcutils.rcutils_uint8_array_fini.restype = ctypes.c_int
        rcutils.rcutils_uint8_array_fini.argtypes = [ctypes.POINTER(_Bytes)]
        _API = rcl, rcutils
    return _API


def raw_reader(node, msg_type, topic: str, qos):
    """
    Return an rcl subscription of ``node`` on ``topic`` that no executor waits on.

    rclpy's private API (``_rclpy.Subscription``, as ``Node.create_subscription`` builds
    it, without the callback the executor would wake for). The recorder takes from its
    readers itself every ``poll_period``: one wake-up per period however many messages
    came, where an executor callback per message cost three times the CPU per cycle
    (docs/performance.md). Take with ``take_message(msg_type, True)`` (CDR bytes and the
    message info) or :class:`SourceTaker`; destroy with ``destroy_when_not_in_use()``.
    """
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    from rclpy.type_support import check_is_valid_msg_type
    check_is_valid_msg_type(msg_type)  # loads its type support, as create_subscription
    with node.handle:
        return _rclpy.Subscription(node.handle, msg_type, topic, qos.get_c_qos_profile())


def available() -> bool:
    """Return whether rcl and rcutils can be called here."""
    try:
        _api()
        return True
    except (OSError, AttributeError):
        return False


class SourceTaker:
    """
    Take from one subscription: (CDR bytes, publisher GID, sample number) or None.

    ``subscription``: an rclpy Subscription or its rcl handle. After a take,
    ``source_timestamp`` and ``received_timestamp`` (ns) are those of the message taken.
    """

    def __init__(self, subscription, capacity: int = 4096):
        self._handle = getattr(subscription, 'handle', subscription)
        rcl, rcutils = _api()
        self._rcl, self._rcutils = rcl, rcutils
        self._bytes = _Bytes()
        allocator = rcutils.rcutils_get_default_allocator()
        if rcutils.rcutils_uint8_array_init(ctypes.byref(self._bytes), capacity,
                                            ctypes.byref(allocator)) != RET_OK:
            raise OSError('rcutils_uint8_array_init failed')
        self._info = _Info()

    def take(self) -> Optional[Tuple[bytes, bytes, int]]:
        """Return the next queued message with its source, or None when there is none."""
        handle = self._handle
        with handle:  # alive while rcl takes
            ret = self._rcl.rcl_take_serialized_message(
                ctypes.c_void_p(handle.pointer), ctypes.byref(self._bytes),
                ctypes.byref(self._info), None)
        if ret == RET_TAKE_FAILED:
            return None
        if ret != RET_OK:
            raise OSError(f'rcl_take_serialized_message returned {ret}')
        data = ctypes.string_at(self._bytes.buffer, self._bytes.buffer_length)
        return (data, bytes(self._info.publisher_gid.data),
                int(self._info.publication_sequence_number))

    @property
    def source_timestamp(self) -> int:
        """Return the writer's send time (ns) of the message taken last."""
        return int(self._info.source_timestamp)

    @property
    def received_timestamp(self) -> int:
        """Return the reception time (ns) of the message taken last."""
        return int(self._info.received_timestamp)

    def close(self) -> None:
        """Free the buffer."""
        if self._bytes is not None:
            self._rcutils.rcutils_uint8_array_fini(ctypes.byref(self._bytes))
            self._bytes = None
