"""The local Ray instance that ebeac-sweep starts listens on loopback only (Ray has no authentication)."""

from __future__ import annotations

import ipaddress
import socket
import threading

import psutil
import pytest

from ebeac.run.sweep import _init_ray, _is_loopback_address
from ebeac.run.sweep_cli import main as sweep_main


def _is_loopback(ip: str) -> bool:
    addr = ipaddress.ip_address(ip.split("%")[0])
    mapped = getattr(addr, "ipv4_mapped", None)  # ::ffff:127.0.0.1 (an IPv6 socket bound to 127.0.0.1)
    return (mapped or addr).is_loopback


def _listening() -> set[tuple[str, str, int, str]]:
    """(process, ip, port, tcp/udp) of every listening TCP and bound, unconnected UDP socket of this process (the
    driver) and everything under it: gcs_server, raylet, its agents and the workers."""
    me = psutil.Process()
    found = set()
    try:
        processes = [me, *me.children(recursive=True)]
    except psutil.Error:
        return found
    for p in processes:
        try:
            name = "driver" if p.pid == me.pid else p.name()
            conns = (p.net_connections if hasattr(p, "net_connections") else p.connections)(kind="inet")
        except psutil.Error:  # it ended meanwhile
            continue
        for c in conns:
            tcp = c.type == socket.SOCK_STREAM
            if c.laddr and ((tcp and c.status == psutil.CONN_LISTEN) or (not tcp and not c.raddr)):
                found.add((name, c.laddr.ip, c.laddr.port, "tcp" if tcp else "udp"))
    return found


def test_local_ray_instance_listens_on_loopback_only(tmp_path, monkeypatch):
    """A one-trial sweep (SAC on Pendulum); every 0.2 s while it runs, every listening socket of Ray's processes is
    collected. All are on 127.0.0.1 (or ::1), and the GCS, the raylet and a worker were among them."""
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    seen: set[tuple[str, str, int, str]] = set()
    stop = threading.Event()

    def sample():
        while not stop.wait(0.2):
            seen.update(_listening())

    sets = ["env_id=Pendulum-v1", "total_steps=300", "learning_starts=50", "eval_every=100", "eval_episodes=1",
            "hidden=16", "batch_size=16", "tensorboard=false", "replays=false"]  # fmt: skip
    argv = ["--algos", "sac", "--seeds", "0", "--cpus-per-trial", "1", "--sweep-dir", str(tmp_path / "sweep")]
    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    try:
        assert sweep_main([*argv, *[x for kv in sets for x in ("--set", kv)]]) == 0
    finally:
        stop.set()
        sampler.join(timeout=30)
    names = {name for name, *_ in seen}
    assert {"gcs_server", "raylet"} <= names, seen
    assert any(n.startswith("ray::") and not n.endswith("Agent") for n in names), seen  # and a worker
    exposed = sorted(s for s in seen if not _is_loopback(s[1]))
    assert not exposed, f"Ray sockets on non-loopback addresses: {exposed}"


def test_a_cluster_address_is_passed_on_unchanged(monkeypatch):
    """--address (or RAY_ADDRESS) goes to ray.init as before; only the local instance gets the loopback settings,
    and Ray's cluster switch is back as it was after it started."""
    import ray
    from ray._private import ray_constants

    calls = []
    monkeypatch.setattr(ray, "init", lambda **kw: calls.append((kw, ray_constants.ENABLE_RAY_CLUSTER)))
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    before = ray_constants.ENABLE_RAY_CLUSTER
    _init_ray("10.1.2.3:6379")
    monkeypatch.setenv("RAY_ADDRESS", "10.1.2.4:6379")
    _init_ray(None)
    monkeypatch.setenv("RAY_ADDRESS", "local")
    _init_ray(None)
    monkeypatch.delenv("RAY_ADDRESS")
    _init_ray("127.0.0.1:6379")  # a cluster on this machine's loopback (tests/test_cluster_node_loss.py)
    common = dict(include_dashboard=False, ignore_reinit_error=True, log_to_driver=False)
    assert calls == [
        (dict(address="10.1.2.3:6379", **common), before),
        (dict(address="10.1.2.4:6379", **common), before),
        (dict(address="local", _node_ip_address="127.0.0.1", **common), False),
        (dict(address="127.0.0.1:6379", **common), False),  # kept on loopback: not turned into the machine's IP
    ]
    assert ray_constants.ENABLE_RAY_CLUSTER == before


@pytest.mark.parametrize(
    "address, loopback",
    [("127.0.0.1:6379", True), ("localhost:6379", True), ("[::1]:6379", True), ("127.0.0.2:1", True),
     ("10.1.2.3:6379", False), ("head-node:6379", False), ("auto", False), ("ray://127.0.0.1:10001", False)],
)  # fmt: skip
def test_loopback_cluster_addresses_are_recognised(address, loopback):
    assert _is_loopback_address(address) is loopback
