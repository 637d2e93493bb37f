import os
import subprocess

import pytest


@pytest.fixture(scope="session")
def cli():
    """Runs the playtable CLI built from the same sources."""
    binary = os.environ.get("PLAYTABLE_BIN", "playtable")

    def run(*args):
        return subprocess.run([binary, *map(str, args)], check=True, capture_output=True, text=True)

    run.binary = binary
    return run
