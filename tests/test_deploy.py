"""Past one machine: the Docker image's recipe and deploy/ (HAProxy in front of several vpp-app instances).

The HAProxy test runs Debian's haproxy (``apt-get install haproxy``; .ci/run installs it) on loopback in
front of two instances, with deploy/haproxy.cfg's own settings (only the address and the server lines are
changed), connects scripted tabs through it, kills one instance and checks that new tabs still get a live
session. Without haproxy it is skipped on a developer machine and fails under CI (CI=true).
"""

from __future__ import annotations

import contextlib
import ipaddress
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import yaml

from testkit.scripted import TabThread, free_port, get
from testkit.scripted import wait_for as wait_until

ROOT = Path(__file__).resolve().parents[1]
HAPROXY = shutil.which("haproxy") or "/usr/sbin/haproxy"


def haproxy() -> str:
    if not os.path.exists(HAPROXY):
        if os.environ.get("CI"):
            pytest.fail(f"{HAPROXY} is missing: .ci/run must install Debian's haproxy")
        pytest.skip("haproxy not installed (apt-get install haproxy)")
    return HAPROXY


# ----------------------------------------------------------------------------- the image
def test_the_image_runs_as_a_user_checks_its_health_and_copies_only_the_package() -> None:
    text = (ROOT / "Dockerfile").read_text()
    users = re.findall(r"^USER\s+(\S+)", text, re.M)
    assert users and users[-1] not in ("root", "0")
    assert re.search(r"^HEALTHCHECK .*\n?.*/healthz", text, re.M)
    assert "collada" in text  # the build fails if the UR5's meshes cannot be read
    ignored = (ROOT / ".dockerignore").read_text().split()
    for path in (".git", "tests", "benchmarks", "**/__pycache__"):
        assert path in ignored
    copied = {src for line in re.findall(r"^COPY\s+(.+)$", text, re.M) for src in line.split()[:-1]}
    build = {"pyproject.toml", "setup.py", "MANIFEST.in"}
    data = {"README.md", "CHANGELOG.md", "CONTRIBUTING.md", "docs"}  # what the lessons and the site read (package data)
    assert copied <= build | data | {"vpp", "viewer", "app", "lessons"}, copied


@pytest.mark.slow
def test_the_healthcheck_command_passes_on_a_running_app_and_fails_without_one() -> None:
    text = (ROOT / "Dockerfile").read_text().replace("\\\n", " ")
    (line,) = [ln for ln in text.splitlines() if ln.startswith("HEALTHCHECK")]
    cmd = json.loads(line.split("CMD", 1)[1])
    port = free_port()
    probe = [c.replace("127.0.0.1:8080", f"127.0.0.1:{port}") for c in cmd]
    probe[0] = sys.executable if probe[0] == "python" else probe[0]
    assert subprocess.run(probe, capture_output=True, timeout=30).returncode != 0  # nothing listens
    proc = subprocess.Popen([sys.executable, "-m", "app", "--port", str(port), "--workers", "1"], cwd=ROOT, stdout=subprocess.PIPE)
    try:
        assert proc.stdout is not None and b"vpp-app: open" in proc.stdout.readline()
        assert subprocess.run(probe, capture_output=True, timeout=30).returncode == 0
    finally:
        proc.terminate()
        proc.wait(timeout=30)


def test_the_compose_file_runs_the_image_behind_haproxy() -> None:
    compose = yaml.safe_load((ROOT / "deploy" / "compose.yaml").read_text())
    services = compose["services"]
    assert services["vpp"]["build"]["context"] == ".." and services["vpp"]["deploy"]["replicas"] >= 2
    command = services["vpp"]["command"]  # the instances believe HAProxy's PROXY header, from its fixed address only
    assert command[:1] == ["vpp-app"] and "--tabs-per-client" not in command
    proxy = services["haproxy"]["networks"]["default"]["ipv4_address"]
    assert command[command.index("--trusted-proxy") + 1] == proxy
    (pool,) = compose["networks"]["default"]["ipam"]["config"]
    assert ipaddress.ip_address(proxy) in ipaddress.ip_network(pool["subnet"])
    assert ipaddress.ip_address(proxy) not in ipaddress.ip_network(pool["ip_range"])  # never a replica's address
    assert "8080:8080" in services["haproxy"]["ports"]
    lb = (ROOT / "deploy" / services["haproxy"]["build"]["dockerfile"]).read_text()
    assert "apt-get install" in lb and "haproxy" in lb and "haproxy.cfg" in lb


@pytest.mark.slow
def test_the_shipped_haproxy_config_is_valid() -> None:
    out = subprocess.run([haproxy(), "-c", "-f", str(ROOT / "deploy" / "haproxy.cfg")], capture_output=True, text=True, timeout=30)
    assert out.returncode == 0, out.stdout + out.stderr
    text = (ROOT / "deploy" / "haproxy.cfg").read_text()
    assert "balance leastconn" in text and "timeout tunnel" in text and "/healthz" in text
    assert re.search(r"^\s*default-server .*\bsend-proxy-v2\b", text, re.M)  # each client's address, to every instance


# ----------------------------------------------------------------------------- two instances behind HAProxy
def loopback_config(lb_port: int, ports: list[int]) -> str:
    """deploy/haproxy.cfg with a loopback address and one server line per instance (and no Docker DNS)."""
    text = (ROOT / "deploy" / "haproxy.cfg").read_text()
    text = re.sub(r"^resolvers docker\n(?:[ \t]+.*\n)+", "", text, flags=re.M)
    text = text.replace("    bind :8080", f"    bind 127.0.0.1:{lb_port}")
    servers = "".join(f"    server app{i} 127.0.0.1:{p} check cookie app{i}\n" for i, p in enumerate(ports))
    text, n = re.subn(r"^    server-template .*\n", servers, text, flags=re.M)
    assert n == 1
    return text


def answers(port: int) -> bool:
    try:
        return get(port, "/healthz")[0] == 200
    except OSError:
        return False


def start_instance(port: int, *options: str) -> subprocess.Popen[bytes]:
    """An instance as deploy/compose.yaml runs it behind HAProxy: believing the PROXY header of HAProxy's address
    (here loopback's 127.0.0.1; the students connect from other loopback addresses)."""
    cmd = [sys.executable, "-m", "app", "--port", str(port), "--workers", "1", "--trusted-proxy", "127.0.0.1", *options]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE)
    assert proc.stdout is not None and b"vpp-app: open" in proc.stdout.readline()
    return proc


Balanced = tuple[int, list[int], list[subprocess.Popen[bytes]]]


@contextlib.contextmanager
def balancing(tmp_path: Path, *options: str, instances: int = 2) -> Iterator[Balanced]:
    """HAProxy with deploy/haproxy.cfg on loopback in front of ``instances`` instances started with ``options``."""
    exe = haproxy()
    ports, lb_port = [free_port() for _ in range(instances)], free_port()
    apps = [start_instance(p, *options) for p in ports]
    cfg = tmp_path / "haproxy.cfg"
    cfg.write_text(loopback_config(lb_port, ports))
    lb = subprocess.Popen([exe, "-db", "-f", str(cfg)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        wait_until(lambda: lb.poll() is not None or answers(lb_port), 30, "haproxy to forward")
        assert lb.poll() is None, lb.stderr.read().decode() if lb.stderr else ""
        yield lb_port, ports, apps
    finally:
        lb.terminate()
        lb.wait(timeout=10)
        for a in apps:
            if a.poll() is None:
                a.terminate()
            a.wait(timeout=30)


@pytest.fixture()
def balanced(tmp_path: Path) -> Iterator[Balanced]:
    with balancing(tmp_path) as b:
        yield b


def live(port: int, source: str | None = None, headers: dict[str, str] | None = None) -> TabThread:
    """A tab through haproxy whose session is seen to run; ``source``: from that loopback address (a student)."""
    tab = TabThread(f"ws://127.0.0.1:{port}/", headers, source).start()
    tab.wait_for(lambda t: len(t.sim) >= 2 and t.sim[-1][1] > t.sim[0][1], 60, "a live session through haproxy")
    return tab


def tabs_on(port: int) -> int:
    return int(json.loads(get(port, "/healthz")[2])["tabs"])


def clients_on(port: int) -> int:
    return int(json.loads(get(port, "/healthz")[2])["clients"])


@pytest.mark.slow
def test_haproxy_spreads_tabs_over_two_instances_and_survives_one_killed(balanced: Balanced) -> None:
    lb_port, ports, apps = balanced
    first = [live(lb_port, f"127.0.0.{40 + i}") for i in range(4)]  # four students
    try:
        assert [tabs_on(p) for p in ports] == [2, 2]  # least connections
        apps[0].send_signal(signal.SIGKILL)  # one instance dies (its worker dies with it)
        apps[0].wait(timeout=10)
        t0 = time.monotonic()
        wait_until(lambda: sum(1 for t in first if t.tab.closed) >= 2, 20, "its two tabs to drop")
        again = [live(lb_port, f"127.0.0.{50 + i}") for i in range(3)]
        seconds = time.monotonic() - t0
        try:
            assert tabs_on(ports[1]) == 2 + 3
            print(f"3 new live tabs through haproxy {seconds:.1f} s after one of two instances was killed")
        finally:
            for t in again:
                t.stop()
    finally:
        for t in first:
            t.stop()


@pytest.mark.slow
def test_through_haproxy_each_student_has_their_own_address_and_limit(tmp_path: Path) -> None:
    """Four students from four addresses, one tab each allowed (--tabs-per-client 1): all four get a live tab, the
    instance counts four clients, and a student's second tab is refused by their own limit, whatever address the
    X-Forwarded-For header they send names (HAProxy's PROXY header says who they are)."""
    with balancing(tmp_path, "--tabs-per-client", "1", instances=1) as (lb_port, ports, _):
        students = [live(lb_port, f"127.0.0.{i}") for i in range(31, 35)]
        try:
            assert [tabs_on(p) for p in ports] == [4] and [clients_on(p) for p in ports] == [4]
            for spoof in ({}, {"X-Forwarded-For": "10.9.9.9"}):
                again = TabThread(f"ws://127.0.0.1:{lb_port}/", spoof, "127.0.0.31").start()
                again.stop()
                assert again.tab.closed is not None and "429" in again.tab.closed, again.tab.closed
            assert sum(tabs_on(p) for p in ports) == 4
        finally:
            for t in students:
                t.stop()
