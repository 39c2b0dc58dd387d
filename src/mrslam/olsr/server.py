"""A threaded TCP server that answers like olsrd 0.9.8's txtinfo (or jsoninfo) plugin.

Usage::

    srv = OlsrStandinServer("127.0.1.3", 2006, provider)   # provider() -> NodeState
    srv.start()              # binds (SO_REUSEADDR), serves in a daemon thread
    ...                      # srv.address == (host, actual_port); port 0 = ephemeral
    srv.stop()               # closes the listener, joins the thread

or ``with OlsrStandinServer(...) as srv: ...``.

Each connection is served like lib/info does: one request line is read
(at most 1023 bytes, up to the first LF/CR, or whatever arrived when
``request_timeout`` expires -- a silent client gets ``error: 408 Request
Timeout``), ``state_provider()`` is called, the whole reply is sent and
the connection is closed.  ``state_provider()`` must return a
:class:`~mrslam.olsr.standin.NodeState` (or a dict with its fields); if it
returns None the connection is closed with no bytes (like a daemon whose
access rules reject the client), and if it raises (or returns something
that is not a state), the client gets ``error: 500 Internal Server Error``.

By default only 127.0.0.0/8 (and ::1) may be bound; Linux routes all of
127.0.0.0/8 to ``lo``, so one address per simulated robot needs no setup.
"""

import ipaddress
import logging
import socket
import socketserver
import threading
import time

from .client import DEFAULT_PORTS
from .standin import REQUEST_BUFFER, jsoninfo_reply, txtinfo_reply

__all__ = ["OlsrStandinServer"]

log = logging.getLogger(__name__)


def _read_request(sock, timeout):
    """Read until EOL, REQUEST_BUFFER bytes, EOF or ``timeout``; returns (bytes, timed_out)."""
    deadline = time.monotonic() + timeout
    buf = b""
    while len(buf) < REQUEST_BUFFER and b"\n" not in buf and b"\r" not in buf:
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            return buf, not buf
        sock.settimeout(remaining)
        try:
            chunk = sock.recv(REQUEST_BUFFER - len(buf))
        except socket.timeout:
            return buf, not buf
        except OSError:
            break
        if not chunk:
            break
        buf += chunk
    return buf, False


class _Handler(socketserver.BaseRequestHandler):
    def handle(self):
        srv = self.server.owner
        sock = self.request
        try:
            req, timed_out = _read_request(sock, srv.request_timeout)
            try:
                state = srv.state_provider()
                if state is None:
                    return
                reply = srv._reply(req, state, 408 if timed_out else None)
            except Exception:                     # provider bug or bad state: answer like olsrd's 500
                log.exception("olsrd stand-in: state_provider failed or returned a bad state")
                reply = srv._reply(req, {"main_ip": "0.0.0.0"}, 500)
            sock.settimeout(srv.send_timeout)
            sock.sendall(reply)
            try:
                sock.shutdown(socket.SHUT_WR)
            except OSError:
                pass
        except OSError:
            pass                                   # client went away


class _TCPServer(socketserver.ThreadingTCPServer):
    allow_reuse_address = True
    daemon_threads = True
    request_queue_size = 16


class OlsrStandinServer:
    """olsrd-like info server for one simulated node (see the module docstring).

    Args:
        host: IP literal to bind (loopback unless ``allow_non_loopback``).
        port: TCP port; 0 picks a free one (see ``address``). Default per plugin.
        state_provider: callable returning the node's NodeState (or dict, or None).
        plugin: "txtinfo" (0.9.8 tables) or "jsoninfo" (0.9.8 one-line JSON).
        request_timeout: seconds to wait for the request line [s].
        send_timeout: seconds allowed to send the reply [s].
    """

    def __init__(self, host="127.0.0.1", port=None, state_provider=None, plugin="txtinfo",
                 request_timeout=1.0, send_timeout=2.0, allow_non_loopback=False):
        if plugin not in DEFAULT_PORTS:
            raise ValueError("plugin must be 'txtinfo' or 'jsoninfo', got %r" % plugin)
        if state_provider is None or not callable(state_provider):
            raise ValueError("state_provider must be a callable returning a NodeState")
        ip = ipaddress.ip_address(host)
        if not ip.is_loopback and not allow_non_loopback:
            raise ValueError("refusing to bind %s: stand-in servers bind loopback addresses only" % host)
        self.host = host
        self.port = DEFAULT_PORTS[plugin] if port is None else int(port)
        if not 0 <= self.port < 65536:
            raise ValueError("port must be in 0..65535, got %r" % (port,))
        self.state_provider = state_provider
        self.plugin = plugin
        self.request_timeout = float(request_timeout)
        self.send_timeout = float(send_timeout)
        self._server = None
        self._thread = None

    def _reply(self, req, state, status):
        fn = txtinfo_reply if self.plugin == "txtinfo" else jsoninfo_reply
        return fn(req, state, status=status)

    @property
    def address(self):
        """(host, port) bound by the last start() (the requested port before that)."""
        if self._server is None:
            return (self.host, self.port)
        return self._server.server_address[:2]

    @property
    def running(self):
        return self._server is not None

    def start(self):
        if self._server is not None:
            return self
        family = socket.AF_INET6 if ":" in self.host else socket.AF_INET
        cls = _TCPServer if family == socket.AF_INET else type("_TCPServer6", (_TCPServer,),
                                                                 {"address_family": family})
        srv = cls((self.host, self.port), _Handler, bind_and_activate=True)
        srv.owner = self
        self._server = srv
        self.port = srv.server_address[1]        # an ephemeral port stays known (and reused) after stop()
        self._thread = threading.Thread(target=srv.serve_forever, kwargs={"poll_interval": 0.1},
                                        name="olsr-standin-%s:%d" % self.address, daemon=True)
        self._thread.start()
        return self

    def stop(self, timeout=2.0):
        srv, th = self._server, self._thread
        self._server = self._thread = None
        if srv is None:
            return
        srv.shutdown()
        srv.server_close()
        if th is not None:
            th.join(timeout)

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()
        return False
