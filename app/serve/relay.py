"""Bytes and websocket frames between a client and an upstream (a worker or a lesson page), bounded per connection.

Whatever a client sends or fails to read, the front holds a few hundred kB
on its behalf at most:

- what goes to a client is copied with a write buffer of WRITE_HIGH_WATER
  bytes (and a kernel send buffer of SEND_BUFFER): a client that has not
  taken it for STALL_S is disconnected (an honest tab reconnects);
- what a tab sends after its handshake is parsed into websocket frames (the
  websockets library's sans-I/O protocol) and forwarded frame by frame:
  messages at most MAX_MESSAGE_BYTES, FRAME_RATE frames a second (past it the
  relay stops reading that socket: the sender waits, nobody else), control
  frames (ping, pong) CONTROL_RATE a second (more are dropped: a ping flood
  cannot make a worker queue pongs), and a tab that has sent no message
  FIRST_MESSAGE_S after its handshake is closed;
- the upstream has CONNECT_TIMEOUT_S to take the request head and
  FIRST_BYTE_S to start its answer.
"""

from __future__ import annotations

import asyncio
import logging
import socket
from collections.abc import Callable, Coroutine

from websockets.frames import Frame, Opcode
from websockets.protocol import SERVER, Protocol

from app.serve.limits import Bucket

CONNECT_TIMEOUT_S = 3.0
"""Time to connect to a worker or a lesson page, and for it to take the request head [s]."""
FIRST_BYTE_S = 5.0
"""Time a worker or a lesson page has to start its answer [s]."""
FIRST_MESSAGE_S = 5.0
"""Time a tab has, after its handshake, to send its first message (the page sends its camera at once) [s]."""
MAX_MESSAGE_BYTES = 128 * 1024
"""Longest message a tab may send (the guard allows 64 kB; the page sends a few kB)."""
FRAME_RATE, FRAME_BURST = 400.0, 800.0
"""Frames a tab may send per second, sustained and in a burst (twice the guard's message rate)."""
CONTROL_RATE, CONTROL_BURST = 2.0, 10.0
"""Pings and pongs of a tab forwarded per second (a browser sends none; websockets clients one every 20 s)."""
WRITE_HIGH_WATER = 256 * 1024
"""Bytes queued for a client before the front stops reading what goes to it [B]."""
SEND_BUFFER = 128 * 1024
"""The kernel's send buffer of a client socket [B] (bounded, so a client that does not read is seen quickly)."""
STALL_S = 5.0
"""A client that takes nothing of a full write buffer for this long is disconnected [s]."""
CHUNK = 1 << 16

log = logging.getLogger("vpp-app")
Warn = Callable[..., None]
"""(key, text, *args) -> None: a warning bounded in time (app.serve.limits.RateLog)."""


class Stalled(Exception):
    """A client took nothing of a full write buffer for STALL_S."""


def bound(writer: asyncio.StreamWriter) -> None:
    """Give a client's connection its bounded buffers (the kernel's and asyncio's)."""
    sock = writer.get_extra_info("socket")
    try:
        if sock is not None:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, SEND_BUFFER)
        writer.transport.set_write_buffer_limits(high=WRITE_HIGH_WATER)
    except OSError:
        pass


async def send(writer: asyncio.StreamWriter, data: bytes, stall_s: float = STALL_S) -> None:
    """Write; wait (at most stall_s, else Stalled) only when the buffer is past its high-water mark."""
    writer.write(data)
    if writer.transport.get_write_buffer_size() > WRITE_HIGH_WATER:
        try:
            await asyncio.wait_for(writer.drain(), stall_s)
        except asyncio.TimeoutError:
            raise Stalled from None


async def answer(writer: asyncio.StreamWriter, data: bytes) -> None:
    """Send a whole answer (at most STALL_S to take it) and close."""
    try:
        writer.write(data)
        await asyncio.wait_for(writer.drain(), STALL_S)
    except (ConnectionError, OSError, asyncio.TimeoutError):
        pass
    finally:
        writer.close()


async def pipe(reader: asyncio.StreamReader, writer: asyncio.StreamWriter, stall_s: float = STALL_S) -> None:
    """Copy bytes until EOF; a writer whose buffer stays full for stall_s ends the copy."""
    try:
        while data := await reader.read(CHUNK):
            await send(writer, data, stall_s)
    except Stalled:
        log.info("a client took nothing for %.0f s with a full buffer: disconnected", stall_s)
    except (ConnectionError, OSError):
        pass
    finally:
        writer.close()


async def frames(
    reader: asyncio.StreamReader, up_writer: asyncio.StreamWriter, warn: Warn, on_message: Callable[[], None] | None = None
) -> None:
    """Relay a tab's websocket frames upstream, checked and paced (see the module's docstring); ``on_message()`` on each
    data frame (a lesson page's tab that sends nothing is idle: app.serve.pool)."""
    proto = Protocol(SERVER, max_size=MAX_MESSAGE_BYTES)
    paced, control = Bucket(FRAME_RATE, FRAME_BURST), Bucket(CONTROL_RATE, CONTROL_BURST)
    got_message = asyncio.Event()
    deadline = asyncio.get_running_loop().call_later(FIRST_MESSAGE_S, lambda: None if got_message.is_set() else reader.feed_eof())
    why = ""
    try:
        while data := await reader.read(CHUNK):
            proto.receive_data(data)
            proto.data_to_send()  # the protocol's own answers (pongs, a close) are the worker's to send: dropped
            for frame in proto.events_received():
                if not isinstance(frame, Frame):
                    continue
                wait = paced.wait()
                if wait > 0.0:
                    await asyncio.sleep(wait)  # stop reading: the sender waits, nobody else
                if frame.opcode in (Opcode.PING, Opcode.PONG) and not control.allow():
                    continue
                if frame.opcode in (Opcode.TEXT, Opcode.BINARY, Opcode.CONT):
                    got_message.set()
                    if on_message is not None:
                        on_message()
                await send(up_writer, frame.serialize(mask=True))
                if frame.opcode is Opcode.CLOSE:
                    return
            if proto.parser_exc is not None:
                why = f"{type(proto.parser_exc).__name__}: {str(proto.parser_exc)[:100]}"
                break
        if not got_message.is_set() and not why:
            why = f"no message within {FIRST_MESSAGE_S:g} s of the handshake"
    except (ConnectionError, OSError, Stalled):
        pass
    finally:
        deadline.cancel()
        if why:
            warn(f"frames:{why[:30]}", "a tab's connection closed: %s", why)
        up_writer.close()
        if why:
            raise ConnectionResetError(why)


async def relay(
    head: bytes,
    reader: asyncio.StreamReader,
    writer: asyncio.StreamWriter,
    upstream: tuple[asyncio.StreamReader, asyncio.StreamWriter],
    is_tab: bool,
    warn: Warn,
    first_byte_s: float = FIRST_BYTE_S,
    on_message: Callable[[], None] | None = None,
    on_answer: Callable[[], None] | None = None,
) -> bool:
    """Send the head upstream, then relay both ways. False (nothing sent to the client yet) if upstream closed or
    did not start its answer within ``first_byte_s``: the caller may try elsewhere. ``on_answer()`` once the
    upstream's answer starts.

    The client's further bytes are relayed once the answer starts (the pages send GETs, and a websocket
    sends nothing before its 101): a tab's as websocket frames, checked; anything else as bytes.
    """
    up_reader, up_writer = upstream
    try:
        up_writer.write(head)
        await asyncio.wait_for(up_writer.drain(), CONNECT_TIMEOUT_S)
        first = await asyncio.wait_for(up_reader.read(CHUNK), first_byte_s)
    except (ConnectionError, OSError, asyncio.TimeoutError):
        first = b""
    if not first:
        up_writer.close()
        return False
    if on_answer is not None:
        on_answer()
    upgraded = is_tab and first.startswith(b"HTTP/1.1 101")
    try:
        await send(writer, first)
        up: Coroutine[object, object, None] = frames(reader, up_writer, warn, on_message) if upgraded else pipe(reader, up_writer)
        await asyncio.gather(up, pipe(up_reader, writer))
    except (asyncio.CancelledError, Stalled, ConnectionError, OSError):
        pass
    finally:
        writer.close()
        up_writer.close()
    return True
