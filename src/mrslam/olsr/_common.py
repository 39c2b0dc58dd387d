"""Helpers shared by the txtinfo and jsoninfo parsers (input coercion, HTTP preamble)."""

import ipaddress
import re

from .model import OlsrParseError

_HTTP_STATUS = re.compile(r"^HTTP/(\d)\.(\d) (\d{3})(?: (.*))?$")


def to_bytes(data):
    """Accept bytes, bytearray, memoryview or str; anything else is a parse error."""
    if isinstance(data, (bytes, bytearray, memoryview)):
        return bytes(data)
    if isinstance(data, str):
        return data.encode("utf-8", errors="surrogateescape")
    raise OlsrParseError("expected bytes or str, got %s" % type(data).__name__)


def decode(raw):
    """Bytes -> str without ever raising (undecodable bytes become U+FFFD)."""
    return raw.decode("utf-8", errors="replace")


def split_http(raw):
    """Split an optional HTTP response preamble off ``raw`` (bytes).

    Returns ``(status, reason, headers, body, flavour_hint)``; ``status`` is
    None when ``raw`` does not start with ``HTTP/``.  Handles CRLF (0.9.8
    lib/info) and LF (0.6.6.2's fixed ``HTTP/1.0 200 OK`` preamble).  A
    preamble without its terminating empty line, or a body shorter than its
    ``Content-Length``, is a truncated reply.
    """
    if not raw.startswith(b"HTTP/"):
        return None, None, {}, raw, None
    ends = [(i, n) for i, n in ((raw.find(b"\r\n\r\n"), 4), (raw.find(b"\n\n"), 2)) if i >= 0]
    if not ends:
        raise OlsrParseError("truncated HTTP header (no empty line)")
    end, n = min(ends)
    head, body = raw[:end], raw[end + n:]
    lines = decode(head).replace("\r\n", "\n").split("\n")
    m = _HTTP_STATUS.match(lines[0])
    if not m:
        raise OlsrParseError("bad HTTP status line %r" % lines[0][:60])
    status, reason = int(m.group(3)), (m.group(4) or "").strip()
    headers = {}
    for line in lines[1:]:
        if ":" not in line:
            raise OlsrParseError("bad HTTP header line %r" % line[:60])
        k, v = line.split(":", 1)
        headers[k.strip().lower()] = v.strip()
    if "content-length" in headers:
        cl = headers["content-length"]
        if not cl.isdigit() or len(cl) > 12:
            raise OlsrParseError("bad Content-Length %r" % cl[:20])
        if len(body) < int(cl):
            raise OlsrParseError("truncated body: %d of %s bytes" % (len(body), cl))
        body = body[:int(cl)]
    # 0.6.6.2 txtinfo sends exactly 'HTTP/1.0 200 OK\nContent-type: text/plain\n\n'
    hint = "0.6.6.2" if (n == 2 and "server" not in headers) else "0.9.8"
    return status, reason, headers, body, hint


def check_ip(s, what="address"):
    """Validate an IPv4/IPv6 address string; returns it unchanged."""
    if not isinstance(s, str) or not s or len(s) > 64:
        raise OlsrParseError("bad %s %r" % (what, s if not isinstance(s, str) else s[:40]))
    try:
        ipaddress.ip_address(s)
    except ValueError:
        raise OlsrParseError("bad %s %r" % (what, s[:40])) from None
    return s


def split_prefix(s):
    """'192.0.2.3/32' -> ('192.0.2.3', 32); a bare address gets its full length."""
    if not isinstance(s, str):
        raise OlsrParseError("bad destination %r" % (s,))
    if "/" in s:
        addr, plen = s.split("/", 1)
        if not plen.isdigit() or len(plen) > 3:
            raise OlsrParseError("bad prefix length in %r" % s[:40])
        check_ip(addr, "destination")
        n = int(plen)
        if n > (32 if ":" not in addr else 128):
            raise OlsrParseError("bad prefix length in %r" % s[:40])
        return addr, n
    check_ip(s, "destination")
    return s, (32 if ":" not in s else 128)
