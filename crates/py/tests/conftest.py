"""Fixtures of the airloop Python suite: run against the INSTALLED package (`cargo xtask test`
installs ./crates/py into a venv under target/ first)."""

import os
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[3]


@pytest.fixture(scope="session")
def root():
    return ROOT


@pytest.fixture(scope="session")
def airloop_bin():
    """The CLI binary whose JSON the package must reproduce (AIRLOOP_BIN, else target/release)."""
    p = pathlib.Path(os.environ.get("AIRLOOP_BIN", ROOT / "target" / "release" / "airloop"))
    if not p.is_file():
        pytest.skip(f"no airloop binary at {p} (cargo build --release -p airloop)")
    return p


@pytest.fixture()
def bellows():
    import airloop

    return airloop.load("double_bellows")
