"""Shared fixtures: the CLI binary the Python package is compared with.

`cargo xtask pytest` builds it (the test profile's, target/debug) and sets
HERTZCHAIN_BIN; without that variable the tests use target/debug/hertzchain
of this checkout.
"""

import json
import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def cli():
    path = pathlib.Path(os.environ.get("HERTZCHAIN_BIN", ROOT / "target" / "debug" / "hertzchain"))
    if not path.exists():
        pytest.fail(f"the hertzchain binary is missing at {path}: run `cargo xtask pytest` (it builds it)")

    class Cli:
        def __call__(self, *args, check=True):
            p = subprocess.run([str(path), *map(str, args)], capture_output=True, text=True)
            if check and p.returncode != 0:
                raise AssertionError(f"hertzchain {' '.join(map(str, args))} failed: {p.stderr}")
            return p

        def json(self, *args):
            return json.loads(self(*args, "--format", "json").stdout)

    return Cli()
