"""
Reliability: no packet leaves loopback during a flight.

Design, where this machine allows a packet socket (CAP_NET_RAW): capture every packet
the machine sends, on every interface, while a short lockstep flight runs in its own
domain, and count the UDP and TCP packets whose destination port is one of that domain's
RTPS ports (7400 + 250 x domain and the 250 after it, the DDS port mapping). On
loopback there must be some (the capture sees the graph's discovery: the check can
fail), on every other interface none. Nothing is sent by the test itself.

Without the capability the fallback reads the TX packet counters of every non-loopback
interface in /proc/net/dev over a quiet baseline window, then over the flight's window;
the flight's delta must not exceed the baseline's, scaled to the flight's window when
that is longer (the machine's own traffic shows up in both; up to ATTEMPTS pairs, one
must pass).
"""

import socket
import struct
import threading
import time

import graph_harness as gh
import pytest
from quad_smc_nn.ros import topics

ETH_P_ALL = 0x0003
PACKET_OUTGOING = 4
ARPHRD_ETHER, ARPHRD_LOOPBACK = 1, 772
BASELINE = 4.0  # s
ATTEMPTS = 3


def rtps_ports(domain: int) -> range:
    """Return the RTPS port range of a domain (PB 7400, DG 250)."""
    return range(7400 + 250 * domain, 7400 + 250 * (domain + 1))


def destination_port(frame: bytes, hatype: int):
    """Return (protocol, destination port) of a UDP or TCP packet in ``frame``, else None."""
    if hatype in (ARPHRD_ETHER, ARPHRD_LOOPBACK):
        if len(frame) < 14:
            return None
        ethertype, offset = struct.unpack_from('!H', frame, 12)[0], 14
    else:
        return None
    if ethertype == 0x0800 and len(frame) >= offset + 20:
        protocol = frame[offset + 9]
        offset += (frame[offset] & 0x0F) * 4
    elif ethertype == 0x86DD and len(frame) >= offset + 40:
        protocol = frame[offset + 6]  # no extension headers on this path
        offset += 40
    else:
        return None
    if protocol not in (6, 17) or len(frame) < offset + 4:
        return None
    return protocol, struct.unpack_from('!H', frame, offset + 2)[0]


class Capture:
    """Count outgoing packets to a port range, per interface, in a thread."""

    def __init__(self, ports: range):
        self.ports, self.counts, self.other = ports, {}, {}
        self.sock = socket.socket(socket.AF_PACKET, socket.SOCK_RAW, socket.htons(ETH_P_ALL))
        self.sock.settimeout(0.05)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        while not self._stop.is_set():
            try:
                frame, (ifname, _, pkttype, hatype, _) = self.sock.recvfrom(65535)
            except socket.timeout:
                continue
            if pkttype != PACKET_OUTGOING and ifname != 'lo':
                continue  # received from elsewhere (on lo every packet is both)
            found = destination_port(frame, hatype)
            if found is not None and found[1] in self.ports:
                self.counts[ifname] = self.counts.get(ifname, 0) + 1
            elif ifname != 'lo':
                self.other[ifname] = self.other.get(ifname, 0) + 1

    def close(self):
        """Stop capturing; return ({interface: packets to the domain's ports}, other)."""
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.sock.close()
        return self.counts, self.other


def capture_allowed() -> bool:
    """Whether this process may open a packet socket."""
    try:
        socket.socket(socket.AF_PACKET, socket.SOCK_RAW, socket.htons(ETH_P_ALL)).close()
    except (PermissionError, OSError, AttributeError):
        return False
    return True


def _fly(domain: int, duration: float):
    observer = gh.Observer(domain, [topics.ODOM])
    try:
        with gh.Graph(domain, {'graph.time_mode': 'lockstep', 'sim.duration': duration,
                               'sim_node.on_finish': 'exit',
                               'sim_node.wait_for_subscribers': 2}) as graph:
            gh.wait_for(lambda: graph.processes['quad_sim_node'].poll() is not None, 120,
                        'the flight to finish')
    finally:
        observer.close()
    assert observer.last_stamp(topics.ODOM) >= duration - 1e-6


def test_the_parser_reads_udp_ports_of_ipv4_and_ipv6_frames():
    udp = struct.pack('!HHHH', 40000, 7650, 8, 0)
    ipv4 = bytes([0x45, 0, 0, 28, 0, 0, 0, 0, 64, 17, 0, 0]) + bytes(8) + udp
    ipv6 = struct.pack('!IHBB', 6 << 28, 8, 17, 64) + bytes(32) + udp
    for ethertype, packet in ((0x0800, ipv4), (0x86DD, ipv6)):
        frame = bytes(12) + struct.pack('!H', ethertype) + packet
        assert destination_port(frame, ARPHRD_ETHER) == (17, 7650)
    assert destination_port(bytes(12) + struct.pack('!H', 0x0806) + bytes(28),
                            ARPHRD_ETHER) is None  # ARP
    assert 7650 in rtps_ports(1) and 7650 not in rtps_ports(0)


@pytest.mark.skipif(not capture_allowed(), reason='no packet socket here (CAP_NET_RAW); '
                    'test_a_flight_leaves_the_counters_of_other_interfaces_alone covers it')
def test_no_rtps_packet_of_a_flight_leaves_loopback():
    domain = gh.next_domain()
    capture = Capture(rtps_ports(domain))
    try:
        _fly(domain, 3.0)
    finally:
        counts, other = capture.close()
    assert counts.get('lo', 0) > 0, (counts, other)  # the capture sees the graph's traffic
    off_loopback = {name: n for name, n in counts.items() if name != 'lo'}
    assert not off_loopback, (off_loopback, other)


def _tx_packets():
    """Return the sum of TX packets of the non-loopback interfaces."""
    total = 0
    with open('/proc/net/dev') as f:
        for line in f.readlines()[2:]:
            name, _, fields = line.partition(':')
            if name.strip() != 'lo':
                total += int(fields.split()[9])
    return total


@pytest.mark.skipif(capture_allowed(), reason='the packet capture above is exact here')
def test_a_flight_leaves_the_counters_of_other_interfaces_alone():
    tries = []
    for _ in range(ATTEMPTS):
        baseline_start = _tx_packets()
        time.sleep(BASELINE)  # a measurement window, not a synchronisation
        baseline = _tx_packets() - baseline_start
        start, before = time.monotonic(), _tx_packets()
        _fly(gh.next_domain(), 3.0)
        window, flight = time.monotonic() - start, _tx_packets() - before
        tries.append((flight, baseline, window))
        if flight <= baseline * max(1.0, window / BASELINE):
            return
    raise AssertionError(f'TX packets off loopback (flight, baseline, window s): {tries}')
