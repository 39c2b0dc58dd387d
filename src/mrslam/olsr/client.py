"""Poll olsrd's txtinfo (or jsoninfo) plugin with a hard timeout, a size limit and backoff.

Requests (raw TCP, one line, no HTTP, so no headers come back):

* txtinfo: ``/lin/nei\\n``.  0.9.8 matches the composite exactly and prints
  Neighbors then Links; 0.6.6.2 matches both substrings (captured on both).
* jsoninfo: ``/neighbours\\n``.  0.9.8 answers neighbors + links (captured);
  0.6.6.2 has no such command and falls through to ``/all``, which has both.
  (``/links/neighbors`` relies on composite support, which was not captured
  for jsoninfo.)

One exchange (:meth:`OlsrClient.poll`) never takes longer than ``timeout``
seconds in total (connect + send + receive until the daemon closes) and
reads at most ``max_bytes``.  It raises only :class:`OlsrClientError`
subclasses:

=========================  ====================================================
OlsrConnectError           refused (daemon not started), unreachable, reset
OlsrTimeoutError           no complete reply within ``timeout`` (silent or slow peer)
OlsrReplyTooLarge          more than ``max_bytes`` arrived
OlsrBadReply               garbled or truncated reply (wraps OlsrParseError)
OlsrRemoteError            the daemon answered with an error (404, 403, ...) or
                           closed without a byte (0.6.6.2 access denied)
=========================  ====================================================

After any failure the last good result is kept (``last_info``,
``link_table()``), ``stale`` becomes True and the next attempt is allowed
only after an exponential backoff (``next_attempt_time``): ``backoff_initial
* 2**(failures-1)``, capped at ``backoff_max``.  :meth:`tick` is the
loop-friendly form: it polls only when due and never raises.  The client is
not thread-safe; use one per thread.
"""

import ipaddress
import math
import socket
import time

from .jsoninfo import parse_jsoninfo
from .model import OlsrParseError, link_table
from .txtinfo import parse_txtinfo

__all__ = ["OlsrClient", "OlsrClientError", "OlsrConnectError", "OlsrTimeoutError",
           "OlsrReplyTooLarge", "OlsrBadReply", "OlsrRemoteError", "link_table"]

DEFAULT_PORTS = {"txtinfo": 2006, "jsoninfo": 9090}


def info_port(plugin, value=None):
    """The TCP port of olsrd's ``plugin`` (txtinfo or jsoninfo): ``value`` if given (a ROS
    parameter: an int or its string), else the plugin's default, 2006 or 9090. Raises
    ValueError with a message for an unknown plugin or a port that is not 1..65535."""
    if plugin not in DEFAULT_PORTS:
        raise ValueError("olsrd plugin must be txtinfo or jsoninfo, got %r" % (plugin,))
    if value is None or (isinstance(value, str) and not value.strip()):
        return DEFAULT_PORTS[plugin]
    try:
        port = int(str(value).strip())
    except ValueError:
        raise ValueError("olsrd port must be an integer 1..65535, got %r" % (value,)) from None
    if not 1 <= port <= 65535:
        raise ValueError("olsrd port must be an integer 1..65535, got %r" % (value,))
    return port


DEFAULT_REQUESTS = {"txtinfo": b"/lin/nei\n", "jsoninfo": b"/neighbours\n"}


class OlsrClientError(Exception):
    """Base class of everything OlsrClient.poll() raises."""


class OlsrConnectError(OlsrClientError):
    """Connection refused / unreachable / reset (e.g. olsrd not running)."""


class OlsrTimeoutError(OlsrClientError):
    """No complete reply within the timeout."""


class OlsrReplyTooLarge(OlsrClientError):
    """The reply exceeded max_bytes."""


class OlsrBadReply(OlsrClientError):
    """The reply could not be parsed (garbled, truncated, wrong protocol)."""


class OlsrRemoteError(OlsrClientError):
    """olsrd answered with an error (or closed the connection with no data)."""


class OlsrClient:
    """Poller for one olsrd info plugin.

    Args:
        host: IP literal of the daemon (``"localhost"`` means 127.0.0.1; no DNS,
            so nothing can block outside the timeout).
        port: TCP port (default 2006 for txtinfo, 9090 for jsoninfo).
        plugin: ``"txtinfo"`` or ``"jsoninfo"``.
        timeout: hard limit for one exchange [s].
        max_bytes: largest accepted reply [bytes].
        request: request bytes to send (default per plugin, see module docstring).
        stale_after: a good table older than this is stale [s].
        backoff_initial, backoff_max: retry delays after failures [s].
        min_interval: earliest next poll after a success, for :meth:`tick` [s].
        clock: monotonic time source (injectable for tests).
    """

    def __init__(self, host="127.0.0.1", port=None, plugin="txtinfo", timeout=1.0, max_bytes=256 * 1024,
                 request=None, stale_after=5.0, backoff_initial=0.5, backoff_max=30.0, min_interval=0.0,
                 clock=time.monotonic):
        if plugin not in DEFAULT_PORTS:
            raise ValueError("plugin must be 'txtinfo' or 'jsoninfo', got %r" % (plugin,))
        if host == "localhost":
            host = "127.0.0.1"
        try:
            self._family = socket.AF_INET6 if ipaddress.ip_address(host).version == 6 else socket.AF_INET
        except ValueError:
            raise ValueError("host must be an IP address literal, got %r" % (host,)) from None
        if not (timeout > 0 and max_bytes > 0):
            raise ValueError("timeout and max_bytes must be > 0")
        self.host = host
        self.port = info_port(plugin, port)
        self.plugin = plugin
        self.timeout = float(timeout)
        self.max_bytes = int(max_bytes)
        self.request = DEFAULT_REQUESTS[plugin] if request is None else (
            request.encode() if isinstance(request, str) else bytes(request))
        self.stale_after = float(stale_after)
        self.backoff_initial = float(backoff_initial)
        self.backoff_max = float(backoff_max)
        self.min_interval = float(min_interval)
        self.clock = clock
        self._parse = parse_txtinfo if plugin == "txtinfo" else parse_jsoninfo

        self.last_info = None          # last good OlsrInfo
        self.last_good_time = None     # clock() of the last good reply
        self.last_error = None         # the OlsrClientError of the last failed attempt (None after success)
        self.last_attempt_time = None
        self.failures = 0              # consecutive failures
        self.next_attempt_time = -math.inf
        self.polls = 0

    # ------------------------------------------------------------------ state
    def age(self, now=None):
        """Seconds since the last good reply (inf if none)."""
        if self.last_good_time is None:
            return math.inf
        return (self.clock() if now is None else now) - self.last_good_time

    @property
    def stale(self):
        """True if there is no good table, the last attempt failed, or it is older than stale_after."""
        return self.last_info is None or self.last_error is not None or self.age() > self.stale_after

    def due(self, now=None):
        return (self.clock() if now is None else now) >= self.next_attempt_time

    def link_table(self):
        """``{ip: LinkInfo}`` from the last good reply ({} if none yet)."""
        return link_table(self.last_info) if self.last_info is not None else {}

    # ------------------------------------------------------------------ I/O
    def fetch(self):
        """One raw exchange; returns the reply bytes.  Raises OlsrClientError subclasses."""
        deadline = self.clock() + self.timeout
        sock = None
        try:
            sock = socket.socket(self._family, socket.SOCK_STREAM)
            sock.settimeout(self.timeout)
            sock.connect((self.host, self.port))
            self._settimeout(sock, deadline)
            sock.sendall(self.request)
            chunks, total = [], 0
            while True:
                self._settimeout(sock, deadline)
                chunk = sock.recv(min(65536, self.max_bytes + 1 - total))
                if not chunk:
                    break
                chunks.append(chunk)
                total += len(chunk)
                if total > self.max_bytes:
                    raise OlsrReplyTooLarge("reply from %s:%d exceeds %d bytes"
                                            % (self.host, self.port, self.max_bytes))
            return b"".join(chunks)
        except OlsrClientError:
            raise
        except socket.timeout:
            raise OlsrTimeoutError("no complete reply from %s:%d within %.3g s"
                                   % (self.host, self.port, self.timeout)) from None
        except ConnectionRefusedError:
            raise OlsrConnectError("connection to %s:%d refused (olsrd %s not running?)"
                                   % (self.host, self.port, self.plugin)) from None
        except OSError as e:
            raise OlsrConnectError("%s:%d: %s" % (self.host, self.port, e.strerror or e)) from None
        finally:
            if sock is not None:
                try:
                    sock.close()
                except OSError:
                    pass

    def _settimeout(self, sock, deadline):
        remaining = deadline - self.clock()
        if remaining <= 0:
            raise socket.timeout()
        sock.settimeout(remaining)

    def poll(self):
        """Fetch and parse one reply; returns the OlsrInfo.  Updates the stale/backoff state.

        Raises:
            OlsrClientError: (a subclass, see the module docstring); the last good
                table is kept.
        """
        now = self.clock()
        self.last_attempt_time = now
        self.polls += 1
        try:
            raw = self.fetch()
            if not raw:
                raise OlsrRemoteError("%s:%d closed the connection without a reply (access denied?)"
                                      % (self.host, self.port))
            where = "%s reply from %s:%d" % (self.plugin, self.host, self.port)
            try:
                info = self._parse(raw)
            except OlsrParseError as e:
                raise OlsrBadReply("bad %s: %s" % (where, e)) from None
            except Exception as e:        # defensive: the parsers should raise only OlsrParseError
                raise OlsrBadReply("bad %s: %r" % (where, e)) from None
            if info.error:
                raise OlsrRemoteError("%s:%d answered %r" % (self.host, self.port, info.error))
        except OlsrClientError as e:
            self._failed(e)
            raise
        self.last_info = info
        self.last_good_time = self.clock()
        self.last_error = None
        self.failures = 0
        self.next_attempt_time = self.last_good_time + self.min_interval
        return info

    def _failed(self, err):
        self.last_error = err
        self.failures += 1
        delay = min(self.backoff_max, self.backoff_initial * (2.0 ** min(self.failures - 1, 30)))
        self.next_attempt_time = self.clock() + delay

    def tick(self, now=None):
        """Poll if due; never raises.  Returns True when a new good table arrived."""
        if not self.due(now):
            return False
        try:
            self.poll()
            return True
        except OlsrClientError:
            return False
