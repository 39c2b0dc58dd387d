"""Command line: poll an olsrd info plugin, parse a capture, or serve a capture with the stand-in.

    python3 -m mrslam.olsr poll  [--plugin txtinfo|jsoninfo] HOST [PORT]
    python3 -m mrslam.olsr parse FILE...
    python3 -m mrslam.olsr serve [--plugin txtinfo|jsoninfo] HOST PORT CAPTURE   (loopback only)
"""

import argparse
import logging
import sys
import time

from . import OlsrClient, OlsrClientError, OlsrParseError, OlsrStandinServer, link_table, parse_jsoninfo, \
    parse_txtinfo
from .standin import state_from_info


def _print_table(tab):
    if not tab:
        print("  (no links)")
    for ip, li in sorted(tab.items()):
        print("  %-16s LQ %.3f  NLQ %.3f  ETX %7.3f  quality %5.1f %%  SYM %s"
              % (ip, li.lq, li.nlq, li.etx, li.quality_pct, li.sym))


def _parse_any(data):
    try:
        return parse_txtinfo(data)
    except OlsrParseError:
        return parse_jsoninfo(data)


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python3 -m mrslam.olsr", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("poll")
    p.add_argument("--plugin", default="txtinfo", choices=["txtinfo", "jsoninfo"])
    p.add_argument("--timeout", type=float, default=1.0)
    p.add_argument("host")
    p.add_argument("port", type=int, nargs="?")
    p = sub.add_parser("parse")
    p.add_argument("files", nargs="+")
    p = sub.add_parser("serve")
    p.add_argument("--plugin", default="txtinfo", choices=["txtinfo", "jsoninfo"])
    p.add_argument("host")
    p.add_argument("port", type=int)
    p.add_argument("capture", help="a txtinfo/jsoninfo capture to serve (e.g. an /all reply)")
    a = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO)

    if a.cmd == "poll":
        c = OlsrClient(a.host, a.port, plugin=a.plugin, timeout=a.timeout)
        try:
            info = c.poll()
        except OlsrClientError as e:
            print("error: %s" % e, file=sys.stderr)
            return 1
        print("%s %s:%d (%s)" % (a.plugin, c.host, c.port, info.flavour or "?"))
        _print_table(link_table(info))
        return 0
    if a.cmd == "parse":
        rc = 0
        for f in a.files:
            try:
                with open(f, "rb") as fh:
                    info = _parse_any(fh.read())
            except (OSError, OlsrParseError) as e:
                print("%s: error: %s" % (f, e))
                rc = 1
                continue
            print("%s: %s %s, tables %s%s" % (f, info.source, info.flavour or "?", ",".join(sorted(info.tables)),
                                             ", error %r" % info.error if info.error else ""))
            _print_table(link_table(info))
        return rc
    with open(a.capture, "rb") as fh:
        state = state_from_info(_parse_any(fh.read()))
    with OlsrStandinServer(a.host, a.port, lambda: state, plugin=a.plugin) as srv:
        print("serving %s on %s:%d (Ctrl-C to stop)" % (a.plugin, *srv.address))
        try:
            while True:
                time.sleep(1.0)
        except KeyboardInterrupt:
            pass
    return 0


if __name__ == "__main__":
    sys.exit(main())
