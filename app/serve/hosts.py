"""What a listening address means: every interface ("0.0.0.0", "::", "") or one; written once for the whole app."""

from __future__ import annotations

import socket

EVERY_INTERFACE = ("", "0.0.0.0", "::")


def every_interface(host: str) -> bool:
    """True iff listening on ``host`` listens on every interface of the machine."""
    return host in EVERY_INTERFACE


def local_host(host: str) -> str:
    """An address of this machine at which a server listening on ``host`` is reached (loopback for every interface)."""
    return "127.0.0.1" if every_interface(host) else host


def browser_host(host: str) -> str:
    """The host to print in the address a person opens on this machine ("localhost" for every interface)."""
    return "localhost" if every_interface(host) else host


def link_host(host: str) -> str:
    """The host to put in a link that others follow: this machine's name when listening on every interface."""
    return socket.gethostname() if every_interface(host) else host
