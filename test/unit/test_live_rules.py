"""The live view's rules (quad_smc_nn/protocols/live.py), without ROS and without a server."""

from hypothesis import given, strategies as st
import pytest
from quad_smc_nn.protocols.live import (Decimator, is_loopback, listen_address, parameter_name,
                                        split_parameter)


@pytest.mark.parametrize('text, host, port, loopback', [
    ('8765', '127.0.0.1', 8765, True), ('0', '127.0.0.1', 0, True),
    ('127.0.0.1:9000', '127.0.0.1', 9000, True), ('localhost:1', 'localhost', 1, True),
    ('[::1]:8765', '::1', 8765, True), ('127.0.0.2:65535', '127.0.0.2', 65535, True),
    ('0.0.0.0:8765', '0.0.0.0', 8765, False), ('192.168.1.4:8765', '192.168.1.4', 8765, False),
    ('[fe80::1]:8765', 'fe80::1', 8765, False)])
def test_an_address_is_read_with_its_host_and_whether_only_this_machine_reaches_it(
        text, host, port, loopback):
    address = listen_address(text)
    assert (address.host, address.port, address.loopback) == (host, port, loopback)
    assert address.url(4321).endswith(':4321') and address.url().startswith('ws://')


@pytest.mark.parametrize('text, words', [
    ('65536', 'the port is 0-65535'), ('-1', 'the port is 0-65535'),
    ('web', 'the port is a number'), ('example.org:8765', 'the host is an IP address'),
    ('127.0.0.1:', 'the port is a number'), ('[::1]', 'the port is a number'),
    ('1.2.3:80', 'the host is an IP address')])
def test_a_bad_address_is_one_line(text, words):
    with pytest.raises(ValueError) as error:
        listen_address(text)
    assert words in str(error.value) and '\n' not in str(error.value)


def test_the_ipv6_url_has_brackets():
    assert listen_address('[::1]:80').url() == 'ws://[::1]:80'
    assert not is_loopback('example.org')


def test_the_decimator_passes_at_most_one_message_per_period_per_topic():
    d = Decimator(50.0)  # 20 ms
    stamps = range(0, 100_000_000, 4_000_000)  # 250 Hz for 0.1 s
    passed = [t for t in stamps if d.due('/a', t)]
    assert passed == [0, 20_000_000, 40_000_000, 60_000_000, 80_000_000]
    assert d.dropped['/a'] == 25 - 5
    assert d.due('/b', 4_000_000)  # another topic: its own count
    assert d.due('/a', 1_000_000)  # time went back (a new flight): it goes, and starts again
    assert not d.due('/a', 20_000_000) and d.due('/a', 21_000_000)


@given(st.lists(st.integers(0, 10**10), min_size=1, max_size=200),
       st.floats(0.5, 1000.0))
def test_passed_messages_are_a_period_apart_unless_time_went_back(times, rate):
    d = Decimator(rate)
    passed = [t for t in times if d.due('/x', t)]
    assert passed[0] == times[0]
    for a, b in zip(passed, passed[1:]):
        assert b < a or b - a >= d.period_ns
    every = Decimator(0.0)
    assert all(every.due('/x', t) for t in times)


def test_parameter_names_are_node_dot_parameter():
    assert parameter_name('smc_nn_controller_node', 'smc.k1') == '/smc_nn_controller_node.smc.k1'
    assert split_parameter('/smc_nn_controller_node.smc.k1') == ('smc_nn_controller_node',
                                                                 'smc.k1')
    for bad in ('smc.k1', '/node', '/.x', '/node.'):
        with pytest.raises(ValueError, match='is not /NODE.PARAMETER'):
            split_parameter(bad)


def test_quad_bringup_serves_another_host_only_when_named_and_says_so(capsys):
    from bringup_scripts.bringup import live_address
    assert live_address('0').host == '127.0.0.1' and capsys.readouterr().err == ''
    assert live_address('0.0.0.0:0').host == '0.0.0.0'  # named: served, with one warning
    said = capsys.readouterr().err.splitlines()
    assert len(said) == 1 and 'which is not loopback' in said[0] and 'no authentication' in (
        said[0])
