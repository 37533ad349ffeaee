"""The README's Python blocks run as printed: the API a newcomer copies is the API that exists."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"


@pytest.mark.slow
def test_the_python_blocks_run(tmp_path):
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    assert len(blocks) >= 2
    script = tmp_path / "readme.py"
    script.write_text("\n".join(blocks))
    out = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert out.returncode == 0, out.stderr[-2000:]
    header, *rows = out.stdout.splitlines()[:6]
    assert header.split() == ["t_s", "heave_m", "heave_std_m", "roll_rad", "pad_z_m", "pad_z_std_m", "pad_z_true_m"]
    assert len(rows) == 5
    printed = "\n".join([header, *rows])
    assert printed in README.read_text(), "the README shows the output the code prints"
    assert out.stdout.splitlines()[-1] in README.read_text()
