"""Where the real olsrd captures are: ../shared/fixtures/olsrd beside the repo (or $MRSLAM_OLSR_FIXTURES)."""
import os
import pathlib


def _fixture_dir():
    here = pathlib.Path(__file__).resolve()
    cands = [os.environ.get("MRSLAM_OLSR_FIXTURES")]
    cands += [str(p / "shared" / "fixtures" / "olsrd") for p in here.parents]
    for c in cands:
        if c and pathlib.Path(c).is_dir():
            return pathlib.Path(c)
    return here.parent / "no-olsrd-fixtures"


FIX = _fixture_dir()
