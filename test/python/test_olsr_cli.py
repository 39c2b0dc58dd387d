"""python3 -m mrslam.olsr: parse and poll sub-commands (loopback only)."""

import pytest

from mrslam.olsr import LinkState, NodeState, OlsrStandinServer
from mrslam.olsr.__main__ import main
from mrslam.olsr.standin import txtinfo_reply


def test_parse_and_poll(tmp_path, capsys):
    s = NodeState("127.0.1.7", links=[LinkState("127.0.1.8", 184, 155)])
    f = tmp_path / "lin.txt"
    f.write_bytes(txtinfo_reply(b"/lin\n", s))
    bad = tmp_path / "bad.txt"
    bad.write_bytes(b"nonsense")
    assert main(["parse", str(f)]) == 0
    assert "LQ 0.721  NLQ 0.607  ETX   2.279" in capsys.readouterr().out
    assert main(["parse", str(bad)]) == 1
    with OlsrStandinServer("127.0.1.7", 0, lambda: s) as srv:
        port = str(srv.address[1])
        assert main(["poll", "127.0.1.7", port]) == 0
    assert "127.0.1.8" in capsys.readouterr().out
    assert main(["poll", "--timeout", "0.3", "127.0.1.7", port]) == 1          # server gone: refused


def test_usage_error():
    with pytest.raises(SystemExit):
        main([])
