"""Where the front sends a tab when its workers are slow (app.serve.admission), and what keeps a lesson page running
(app.serve.pool): mechanisms checked on stand-ins, no simulation.

A stand-in worker is an asyncio server on loopback that answers a websocket handshake after a delay, with a
``sleep`` process as its "process" (alive, never answering anything itself).
"""

from __future__ import annotations

import asyncio
import collections
import logging
import subprocess
from collections.abc import Iterator
from typing import Any

import pytest

from app.serve.admission import LAST_WAIT_S, REDISPATCH_S, Admission, PerClient
from app.serve.limits import RateLog
from app.serve.pool import LessonPool
from app.serve.relay import FIRST_BYTE_S
from app.serve.supervision import Probes, WorkerTarget
from app.serve.web import parse_head
from app.serve.workers import Worker

HANDSHAKE = (
    b"GET / HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
    b"Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n"
)
ANSWER = b"HTTP/1.1 101 Switching Protocols\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n\r\n"


@pytest.fixture(scope="module")
def pool() -> Iterator[LessonPool]:
    """A lesson pool, never used here (made once: it reads the lesson catalog, seconds of imports)."""
    p = LessonPool()
    yield p
    p.stop()


@pytest.fixture()
def sleepers() -> Iterator[list[subprocess.Popen[str]]]:
    procs: list[subprocess.Popen[str]] = []
    yield procs
    for p in procs:
        p.kill()
        p.wait()


async def stand_in(delay_s: float | None) -> tuple[asyncio.Server, int, list[float]]:
    """A worker that answers each handshake after ``delay_s`` (None: never); the server, its port, when it answered."""
    answered: list[float] = []

    async def serve(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        await reader.readuntil(b"\r\n\r\n")
        if delay_s is None:
            await asyncio.sleep(3600)
        await asyncio.sleep(delay_s or 0.0)
        answered.append(asyncio.get_running_loop().time())
        writer.write(ANSWER)
        await writer.drain()
        await reader.read()  # until the front closes
        writer.close()

    server = await asyncio.start_server(serve, "127.0.0.1", 0)
    return server, int(server.sockets[0].getsockname()[1]), answered


async def a_tab(
    pool: LessonPool, delays: list[float | None], procs: list[subprocess.Popen[str]], warm: bool, back_after: float | None = None
) -> tuple[bytes, Admission]:
    """One tab's handshake through an Admission in front of stand-in workers with these delays; the first bytes
    the tab got. ``warm``: the workers have answered probes before (the front is past its start-up);
    ``back_after``: every worker has missed its last probe, and answers one again after that many seconds."""
    stands = [await stand_in(d) for d in delays]
    workers = []
    for _, port, _ in stands:
        procs.append(subprocess.Popen(["sleep", "120"], text=True))
        workers.append(Worker(procs[-1], port))
    probes = Probes()
    if warm:
        for w in workers:
            probes.heard(WorkerTarget(w.proc.pid))
    if back_after is not None:
        for w in workers:
            probes.missed(WorkerTarget(w.proc.pid), "a test")
            asyncio.get_running_loop().call_later(back_after, probes.heard, WorkerTarget(w.proc.pid))
    tasks: set[asyncio.Task[Any]] = set()
    refused: collections.Counter[str] = collections.Counter()
    warn = RateLog(logging.getLogger("test"), 10.0)
    admission = Admission(workers, pool, probes, None, PerClient(), refused, warn, tasks)

    async def front(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        head = await reader.readuntil(b"\r\n\r\n")
        req = parse_head(head)
        assert not isinstance(req, str)
        await admission.route(req, head, "127.0.0.9", reader, writer)

    server = await asyncio.start_server(front, "127.0.0.1", 0)
    reader, writer = await asyncio.open_connection("127.0.0.1", server.sockets[0].getsockname()[1])
    writer.write(HANDSHAKE)
    first = await asyncio.wait_for(reader.read(12), 60)
    writer.close()
    server.close()
    for s, _, _ in stands:
        s.close()
    await asyncio.sleep(0.1)
    return first, admission


@pytest.mark.slow  # waits past FIRST_BYTE_S
def test_while_no_worker_has_answered_yet_a_tab_waits_rather_than_being_refused(
    pool: LessonPool, sleepers: list[subprocess.Popen[str]]
) -> None:
    """Both workers take longer over their first handshake than their windows (REDISPATCH_S for the first, then
    FIRST_BYTE_S for the other: start-up on a saturated machine): the tab waits for one (connecting), where it got
    502 after both had missed their window."""
    slow = REDISPATCH_S + FIRST_BYTE_S + 1.0
    first, admission = asyncio.run(a_tab(pool, [slow, slow], sleepers, warm=False))
    assert first.startswith(b"HTTP/1.1 101"), first
    assert admission.redispatched == 0
    assert admission.warm()  # the answer counts: the next tab is dispatched as usual


@pytest.mark.slow  # waits FIRST_BYTE_S
def test_at_start_up_a_silent_worker_holds_a_tab_only_its_first_byte_window_while_another_is_left(
    pool: LessonPool, sleepers: list[subprocess.Popen[str]]
) -> None:
    """No worker has answered yet and the first one asked never answers (stopped at start-up): after FIRST_BYTE_S the
    tab goes to the other, where it waited the whole START_WAIT_S for the silent one (on a loaded CI, until it was
    killed 10 s later)."""
    first, admission = asyncio.run(a_tab(pool, [None, 0.0], sleepers, warm=False))
    assert first.startswith(b"HTTP/1.1 101"), first
    assert admission.redispatched == 0  # a start-up wait, not a redispatch of a worker known to answer


def test_once_a_worker_has_answered_a_silent_one_is_passed_over(pool: LessonPool, sleepers: list[subprocess.Popen[str]]) -> None:
    first, admission = asyncio.run(a_tab(pool, [None, 0.0], sleepers, warm=True))
    assert first.startswith(b"HTTP/1.1 101"), first
    assert admission.redispatched == 1  # the silent one missed its REDISPATCH_S window, the other answered
    assert not admission.probes.answering(WorkerTarget(admission.workers[0].proc.pid))


@pytest.mark.slow  # waits past FIRST_BYTE_S
def test_the_last_worker_a_tab_may_go_to_is_waited_for_when_slow(pool: LessonPool, sleepers: list[subprocess.Popen[str]]) -> None:
    """Warm workers, one silent, the other slower than FIRST_BYTE_S (a saturated machine): the tab waits for the
    slow one (up to LAST_WAIT_S), where it was refused after FIRST_BYTE_S."""
    first, admission = asyncio.run(a_tab(pool, [None, FIRST_BYTE_S + 1.0], sleepers, warm=True))
    assert first.startswith(b"HTTP/1.1 101"), first
    assert admission.redispatched == 1 and FIRST_BYTE_S + 1.0 < LAST_WAIT_S


def test_when_every_worker_missed_its_last_probe_a_tab_waits_for_one_to_answer_again(
    pool: LessonPool, sleepers: list[subprocess.Popen[str]]
) -> None:
    first, _ = asyncio.run(a_tab(pool, [0.0, 0.0], sleepers, warm=True, back_after=1.0))
    assert first.startswith(b"HTTP/1.1 101"), first  # not the "do not answer right now" page


# ----------------------------------------------------------------------------- a lesson page's place
def test_a_lesson_page_with_an_open_tab_is_never_idle_however_quiet(pool: LessonPool) -> None:
    with pool.use(7, tab=True):  # a reader's tab, open, sending nothing
        pool._used[7] = pool._heard[7] = -1e9  # its last message an age ago
        assert not pool.idle(7, 0.0)
    assert pool.idle(7, 0.0)  # closed: the page may give way
