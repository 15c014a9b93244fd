"""Ray for the recipes that outgrow one process (chapter 12 on): a local instance by default, or a cluster.

    with ray_session(cfg.ray_address, quiet=cfg.quiet):   # "" → a local instance sized to this machine
        workers = [Worker.options(**actor_options(address, n)).remote(...) for ...]

A local instance starts without the dashboard and with quiet logs, and is shut down when the block exits,
on an error and on Ctrl-C alike. ``auto`` or ``host:port`` joins a running cluster (``ray start --head`` on
one node, ``ray start --address <head>:6379`` on the others); an address nobody answers is a ConfigError.
Only what this process started is shut down: never ``ray stop``, which kills every Ray process on the machine.
"""

from __future__ import annotations

import contextlib
import logging
import os
import socket

from envs.errors import ConfigError


def check_address(address: str) -> None:
    """A ConfigError unless ``address`` is empty, ``auto`` or a ``host:port`` that accepts connections."""
    if address in ("", "auto") or address.startswith("ray://"):
        return
    host, sep, port = address.rpartition(":")
    if not sep or not host or not port.isdigit():
        raise ConfigError("ray_address", address, "empty (a local Ray instance), auto, or host:port of a "
                          "cluster's head node (e.g. 10.0.0.1:6379)")
    try:
        socket.create_connection((host, int(port)), timeout=5).close()
    except OSError as e:
        raise ConfigError("ray_address", address, f"no Ray head node answers there ({e.strerror or e}); start "
                          "one with `ray start --head` or leave --ray-address empty for a local instance") from None


@contextlib.contextmanager
def ray_session(address: str = "", *, quiet: bool = False):
    """Ray initialised for the block: a local instance (all of this machine's cores) when ``address`` is empty,
    else the cluster at ``address``."""
    import ray

    check_address(address)
    if ray.is_initialized():  # a caller (a test, a notebook) owns the session: use it, leave it running
        yield
        return
    kwargs = dict(include_dashboard=False, log_to_driver=not quiet, logging_level=logging.WARNING,
                  configure_logging=True)
    try:
        if address:
            ray.init(address=address, **kwargs)
        else:
            # "local": a new instance of this process's own, even where other Ray instances run on the machine
            # (another recipe, a test's); without it Ray would try to join one of them
            ray.init(address="local", num_cpus=os.cpu_count() or 1, **kwargs)
    except ConnectionError as e:
        raise ConfigError("ray_address", address, f"could not join a Ray cluster ({e}); start one with "
                          "`ray start --head` or leave --ray-address empty for a local instance") from None
    try:
        yield
    finally:
        ray.shutdown()


def actor_options(num_actors: int) -> dict:
    """Ray options of each of ``num_actors`` long-lived workers: restarted by Ray when their process dies, and
    spread over the nodes. On one node the workers share its CPUs (fractions, so more workers than cores still
    start); on a cluster each asks for one CPU and Ray places it where one is free."""
    import ray

    nodes = [n for n in ray.nodes() if n["Alive"]]
    cpus = ray.cluster_resources().get("CPU", 1.0)
    share = min(1.0, cpus / num_actors) if len(nodes) == 1 else 1.0
    return dict(num_cpus=share, max_restarts=-1, max_task_retries=0, scheduling_strategy="SPREAD")
