"""Fixtures of the command-line tests."""

from __future__ import annotations

import signal
from collections.abc import Iterator

import pytest


@pytest.fixture(autouse=True)
def _python_sigint_handler() -> Iterator[None]:
    """Each test starts with Python's own SIGINT handler, as a process of its own would.

    A test process may have inherited another disposition (SIGINT ignored in a pytest-xdist
    worker, or in a run started in the background); the commands' interrupt handling, and the
    tests that check it in process, assume the default. The disposition is restored after.
    """
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)
