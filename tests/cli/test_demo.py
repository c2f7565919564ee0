"""``demo``: a simulated flight straight into a recording."""

from __future__ import annotations

from support.cli import BODY, mavframes
from support.rrd import Recording


def test_demo_writes_demo_rrd_and_says_how_to_open_it(tmp_path):
    r = mavframes("demo", "--duration", "60", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    rrd = tmp_path / "demo.rrd"
    assert rrd.is_file() and f"rerun {rrd}" in r.stdout
    assert len(Recording(rrd).column(BODY, "Transform3D:quaternion")) == 600
