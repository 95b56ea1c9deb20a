"""Every ```python block of README.md runs as written, in an empty folder, with this environment's Python."""

import os
import pathlib
import re
import subprocess
import sys

import pytest

README = pathlib.Path(__file__).resolve().parent.parent / "README.md"
BLOCKS = re.findall(
    r"^```python\n(.*?)^```", README.read_text(encoding="utf-8"), flags=re.DOTALL | re.MULTILINE
)


def test_readme_has_python_examples():
    assert BLOCKS, f"no ```python block found in {README}"


@pytest.mark.parametrize("index", range(len(BLOCKS)))
def test_readme_python_block_runs_in_an_empty_folder(index, tmp_path):
    # A user's fresh shell: nothing on the path but the installed package, nothing in the folder.
    env = {key: value for key, value in os.environ.items() if key != "PYTHONPATH"}
    env.setdefault("OPENBLAS_NUM_THREADS", "1")
    done = subprocess.run(
        [sys.executable, "-c", BLOCKS[index]],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, f"README.md python block {index} failed:\n{done.stderr[-3000:]}"
