"""Network addresses as options give them: ``udp://HOST:PORT``, ``ws://HOST:PORT/PATH``,
``nats://HOST:PORT``. The one parser every input and output uses."""

from __future__ import annotations

import socket
from dataclasses import dataclass
from urllib.parse import urlsplit

from .errors import ConfigError

__all__ = ["Address", "parse_address", "resolvable"]


@dataclass(frozen=True)
class Address:
    scheme: str
    host: str
    port: int
    path: str = ""

    def __str__(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"{self.scheme}://{host}:{self.port}{self.path}"


def parse_address(
    text: str,
    schemes: tuple[str, ...] = ("udp",),
    *,
    default_port: int | None = None,
    default_path: str = "",
    parameter: str = "address",
    bare: bool = False,
) -> Address:
    """``SCHEME://HOST[:PORT][/PATH]`` with a scheme of ``schemes`` and a port from 1 to
    65535 (``default_port`` when it leaves it out; none: the port is required). ``bare``: a
    text without ``://`` is taken as of the first scheme. :class:`ConfigError` naming the
    ``parameter`` and the form otherwise."""
    form = " or ".join(f"{s}://HOST{'[:PORT]' if default_port else ':PORT'}" for s in schemes)
    u = urlsplit(text if "://" in text or not bare else f"{schemes[0]}://{text}")
    try:
        port = u.port
    except ValueError:
        raise ConfigError(
            f"{parameter} takes {form} with a port from 1 to 65535, got {text!r}",
            parameter=parameter,
        ) from None
    if u.scheme not in schemes or not u.hostname or (port is None and default_port is None):
        raise ConfigError(f"{parameter} takes {form}, got {text!r}", parameter=parameter)
    if port == 0:
        raise ConfigError(f"{parameter} takes a port from 1 to 65535, got {text!r}",
                          parameter=parameter)  # fmt: skip
    return Address(u.scheme, u.hostname, port or int(default_port or 0), u.path or default_path)


def resolvable(host: str) -> None:
    """``OSError`` in one line when ``host`` does not resolve (UDP would drop every datagram
    without a word)."""
    try:
        socket.getaddrinfo(host, None, type=socket.SOCK_DGRAM)
    except OSError:
        raise OSError(f"cannot resolve host {host!r}") from None
