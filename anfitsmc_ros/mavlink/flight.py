"""``fly --mavlink``: controller -> bridge -> MAVLink over UDP loopback -> simulated vehicle -> back.

The child processes, in start order (``fly``'s own ``ProcessGroup``, so they are started,
watched and stopped exactly as in a simulated flight):

1. ``recorder`` into ``<output>/bag`` (when installed);
2. ``mavlink_vehicle_sim`` on ``udpin:127.0.0.1:0``: it prints the port it was given;
3. ``mavlink_bridge`` with ``udpout:127.0.0.1:<port>``, ``offboard_on_start`` and
   ``arm_on_start`` (a simulated vehicle has nobody to press the button);
4. ``reference`` and ``controller`` on the wall clock (no ``/clock``: this is real time).

The bridge stamps odometry with flight time, 0 when OFFBOARD is accepted (negative before, when
the controller holds the reference's first point), and the simulated vehicle starts the
scenario's disturbance clock at that instant, so phases and metrics mean what they mean in the
batch simulator. The flight lasts the scenario's duration from the switch; metrics come from the
bag through ``fly.metrics_from_bag`` (one code path for every flight).
"""
from __future__ import annotations

import json
import sys
import threading
import time
from pathlib import Path

from anfitsmc_ros.core.scenario import Scenario

#: The bridge's stdout line when flight time starts (``{"event": "offboard", ...}``).
OFFBOARD_EVENT = 'offboard'
#: Seconds to wait for the vehicle sim's port and then for the offboard switch.
START_TIMEOUT_S = (30.0, 60.0)
#: Stop order: the command stream first (the bridge's stale-setpoint failsafe then lands the
#: vehicle), the recorder last so it holds every message.
STOP_ORDER = ('controller', 'reference', 'mavlink_bridge', 'mavlink_vehicle_sim', 'recorder')


class _Lines:
    """Collects one child's JSON stdout lines and signals the ones waited for."""

    def __init__(self):
        self.records: list[dict] = []
        self.changed = threading.Event()

    def __call__(self, line: str) -> None:
        try:
            record = json.loads(line)
        except ValueError:
            return
        if isinstance(record, dict):
            self.records.append(record)
            self.changed.set()

    def wait(self, event: str, timeout_s: float, alive) -> dict | None:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            for record in self.records:
                if record.get('event') == event:
                    return record
            if not alive():
                return None
            self.changed.wait(0.05)
            self.changed.clear()
        return None


def vehicle_sim_argv(python: str, scenario_file: Path, profile: str = 'px4') -> list[str]:
    """The simulated vehicle on a free loopback UDP port."""
    return [python, '-m', 'anfitsmc_ros.mavlink.vehicle_sim', '--connection',
            'udpin:127.0.0.1:0', '--scenario', str(scenario_file), '--profile', profile]


def bridge_params(port: int, mode: str = 'attitude') -> dict:
    """The bridge's overrides for a flight against the simulated vehicle."""
    return {'connection': f'udpout:127.0.0.1:{port}', 'offboard_on_start': True,
            'arm_on_start': True, 'setpoint.mode': mode, 'stamp_source': 'offboard'}


def fly_mavlink(scenario: Scenario, scenario_file: Path, controller: str, out_dir: Path,
                env: dict[str, str], record: bool = True, quiet: bool = False,
                timeout_s: float | None = None, mode: str = 'attitude', profile: str = 'px4'):
    """Fly ``scenario`` through MAVLink in real time; returns a ``fly.FlightResult``.

    Raises ``fly.ChildFailed`` naming a child that died, ``TimeoutError`` when the vehicle never
    reached the offboard mode.
    """
    from anfitsmc_ros import fly     # here: fly imports this module for --mavlink
    out_dir.mkdir(parents=True, exist_ok=True)
    record = record and fly._recorder_available()
    bag_dir = out_dir / 'bag' if record else None
    group = fly.ProcessGroup(out_dir / 'logs')
    sim_lines, bridge_lines = _Lines(), _Lines()
    control_rate_hz = float(scenario.control_rate_hz)
    try:
        if record:
            group.start(fly.recorder_spec(bag_dir, scenario, controller, env, sim_time=False))
        sim = group.start(fly.ChildSpec('mavlink_vehicle_sim', vehicle_sim_argv(
            sys.executable, scenario_file, profile), env, on_line=sim_lines))
        listening = sim_lines.wait('listening', START_TIMEOUT_S[0], lambda: sim.process.poll() is None)
        if listening is None:
            raise fly.ChildFailed(sim, sim.process.poll() or 0, 'did not open its port')
        params = bridge_params(int(listening['port']), mode)
        params['telemetry_rate_hz'] = control_rate_hz
        params['wait_for_subscribers'] = 2 if record else 1     # controller (+ recorder)
        bridge = group.start(fly.ChildSpec('mavlink_bridge', fly.node_command(
            'mavlink_bridge', ['mavlink_bridge.yaml'], params), env, on_line=bridge_lines))
        group.start(fly.ChildSpec('reference', fly.node_command(
            'reference', ['reference.yaml'], {'scenario': str(scenario_file)}), env))
        group.start(fly.ChildSpec('controller', fly.node_command(
            'controller', ['vehicle.yaml', 'controller.yaml', 'fly.yaml'],
            {'controller_type': controller, 'control_rate_hz': control_rate_hz}), env))
        if bridge_lines.wait(OFFBOARD_EVENT, START_TIMEOUT_S[1],
                             lambda: bridge.process.poll() is None) is None:
            if bridge.process.poll() is not None:
                raise fly.ChildFailed(bridge, bridge.process.returncode, 'exited before OFFBOARD')
            raise TimeoutError(f'no OFFBOARD within {START_TIMEOUT_S[1]:g} s: see {bridge.log_path}')
        if not quiet:
            mode_name = 'OFFBOARD' if profile == 'px4' else 'GUIDED'
            print(f'[{controller}] {mode_name} through MAVLink: flying {scenario.duration_s:g} s '
                  'in real time', flush=True)
        flight_s = scenario.duration_s + 0.3
        if timeout_s is not None:
            flight_s = min(flight_s, timeout_s)
        try:
            group.watch(timeout_s=flight_s)      # no main child: the timeout ends the flight
        except TimeoutError:
            pass
    except BaseException:
        group.stop(order=list(STOP_ORDER))
        raise
    problems = group.stop(order=list(STOP_ORDER))
    if problems:
        raise problems[0]
    summary = next((r for r in bridge_lines.records if r.get('event') == 'summary'), {})
    result = fly.FlightResult(controller, out_dir, bag_dir, {})
    fly.write_metrics(result, scenario)
    if not quiet and summary:
        print(f'[{controller}] bridge: {summary.get("setpoints_sent", 0)} setpoints sent, '
              f'{summary.get("packets_received", 0)} packets received, '
              f'{summary.get("setpoints_rejected", 0)} setpoints rejected, '
              f'{summary.get("bad_crc", 0)} bad CRC', flush=True)
    return result
