"""Fixtures shared by test files. ``ros_context``: the set-up of the ROS 2 tests: an rclpy context on a domain of its own, discovery on
this host only.

The ROS tests need the ``ros`` extra. scripts/test.sh installs it and sets
``PTINAV_TEST_ROS=1``, which turns a missing rclpy into a failure; elsewhere the tests
are skipped without it.
"""

import itertools
import os

import pytest

_domains = itertools.count()


def _import_rclpy():
    if os.environ.get("PTINAV_TEST_ROS") == "1":
        import rclpy  # must be there: a missing extra is a failure

        return rclpy
    return pytest.importorskip("rclpy")


@pytest.fixture
def ros_context(monkeypatch):
    """An initialised rclpy context on a test-unique domain (1 … 100, from the process id
    and a counter), discovery limited to localhost; shut down after the test."""
    rclpy = _import_rclpy()
    from rclpy.signals import SignalHandlerOptions

    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    monkeypatch.setenv("ROS_LOCALHOST_ONLY", "1")
    domain = 1 + (os.getpid() * 7 + next(_domains)) % 100
    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain))
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
    yield ctx
    rclpy.shutdown(context=ctx)
