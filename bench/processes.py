"""Running the command line as a user does: a fresh process per call, timed from start to exit."""

import pathlib
import subprocess
import sys


def diffprocam_command() -> list[str]:
    """The installed ``diffprocam`` script of this interpreter's environment, else ``python -m diffprocam``."""
    script = pathlib.Path(sys.executable).parent / "diffprocam"
    return [str(script)] if script.exists() else [sys.executable, "-m", "diffprocam"]


def run_process(command: list[str], env: dict) -> str:
    """Run ``command`` and return its stdout; a non-zero exit raises with the end of its stderr."""
    done = subprocess.run(command, env=env, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(command)} failed ({done.returncode}): {done.stderr.strip()[-500:]}")
    return done.stdout
