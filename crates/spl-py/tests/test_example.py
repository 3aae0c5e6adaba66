"""The README's "From Python" example runs as printed, on real data: Gardens
Point day_left against night_right through the pixel front-end."""

import os
import pathlib
import re
import subprocess
import sys

import numpy as np
import spl

from conftest import GARDENS_POINT, ROOT


def test_the_readme_example_runs(tmp_path):
    readme = (ROOT / "README.md").read_text()
    block = re.search(r"<!-- python-example[^>]*-->\n```python\n(.*?)```", readme, re.S)
    assert block, "README.md has no python-example block"
    code = block.group(1)
    assert len(code.strip().splitlines()) < 20
    np.save(tmp_path / "reference.npy", spl.pixels(GARDENS_POINT / "day_left", resize=(64, 32)))
    np.save(tmp_path / "query.npy", spl.pixels(GARDENS_POINT / "night_right", resize=(64, 32)))
    xy = np.loadtxt(GARDENS_POINT / "positions_synthetic.csv", delimiter=",")
    np.savetxt(tmp_path / "positions.csv", xy, delimiter=",")
    (tmp_path / "example.py").write_text(code)
    env = dict(os.environ, MPLBACKEND="Agg")
    p = subprocess.run([sys.executable, "example.py"], cwd=tmp_path, env=env,
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert re.search(r"SeqSLAM: AUC 0\.\d{3}, R@100P", p.stdout), p.stdout
    assert re.search(r"Fusion: AUC [01]\.\d{3}", p.stdout), p.stdout
    png = pathlib.Path(tmp_path / "pr.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
