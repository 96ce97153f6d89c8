"""Thin rclpy nodes: each translates messages to and from the ROS-free core (``anfitsmc_ros.core``)."""

from __future__ import annotations

from pathlib import Path

from anfitsmc_ros.core.config import config_dir

#: The scenario flown when none is named.
DEFAULT_SCENARIO = 'paper'


def scenario_path(value: str | Path = '') -> Path:
    """The scenario file a node or ``fly`` is asked for.

    ``''`` is the paper scenario; a bare name (``hover``) is ``config/scenarios/<name>.yaml``;
    anything else is a path. A path that does not exist is returned as is, so loading it fails
    with the file named.
    """
    text = str(value).strip() or DEFAULT_SCENARIO
    path = Path(text).expanduser()
    if path.exists() or path.suffix in ('.yaml', '.yml') or len(path.parts) > 1:
        return path
    return config_dir() / 'scenarios' / f'{text}.yaml'



def make_executor():
    """The executor every node of the package spins with: rclpy's SingleThreadedExecutor.

    (rclpy.experimental's EventsExecutor dispatches faster but, in these wheels, neither
    receives transient-local data reliably nor stops on SIGINT/SIGTERM, so it is not used.)
    """
    from rclpy.executors import SingleThreadedExecutor
    return SingleThreadedExecutor()
