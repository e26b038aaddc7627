"""Ray, as the commands that run on it start or join it: `compare`, `sweep`, `reproduce` (one
run per task) and `train --workers` (one simulation worker per actor)."""

from __future__ import annotations

import os
import signal
import socket

from harl_aim.errors import UsageError


def check_address(address: str) -> None:
    """Fail fast, in one line, when a Ray head is not reachable at host:port."""
    host, _, port = address.rpartition(":")
    if not host or not port.isdigit():
        raise UsageError(f"--address must be host:port of a Ray head (got {address!r})")
    try:
        with socket.create_connection((host, int(port)), timeout=3.0):
            pass
    except OSError as exc:
        raise UsageError(f"cannot reach a Ray cluster at {address} ({exc.strerror or exc})")\
            from None


def init_ray(workers: int, address: str | None):
    """Ray, started on a local cluster of `workers` CPUs, or joined to the one at `address`."""
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    import logging

    import ray

    # Ray's core installs a C++ handler for SIGTERM that prints a stack trace and ends the
    # process where it is: the command's own handler (the CLI's, which cleans up as Ctrl-C
    # does) is put back once Ray is up
    on_term = signal.getsignal(signal.SIGTERM)
    if address:
        ray.init(address=address, logging_level=logging.ERROR, log_to_driver=False)
    else:
        # "local": always a cluster of our own, never one named by RAY_ADDRESS or left behind
        # by a `ray start` in /tmp/ray, which would refuse num_cpus
        ray.init(address="local", num_cpus=workers, include_dashboard=False,
                 logging_level=logging.ERROR, log_to_driver=False)
    if callable(on_term):
        signal.signal(signal.SIGTERM, on_term)
    return ray
