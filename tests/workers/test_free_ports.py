"""workers.cluster.free_ports: a local cluster's ports are distinct (ports chosen one at a time,
each socket closed before the next, once gave two of Ray's components the same port and
``ray start`` exited: the fresh-clone CI run of 6982d3e)."""

from __future__ import annotations

from workers.cluster import free_ports


def test_free_ports_are_distinct():
    for n in (1, 11, 256):
        ports = free_ports(n)
        assert len(ports) == n and len(set(ports)) == n
        assert all(1024 <= p < 65536 for p in ports)
