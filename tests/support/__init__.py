"""Helpers shared by the tests (imported as ``tests.support...``); fixtures are in conftest.py."""
