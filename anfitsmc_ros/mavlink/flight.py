"""A flight through MAVLink: controller -> bridge -> UDP loopback -> simulated vehicle -> back.

The child processes, in start order (each a plain ``python -m`` command, as ``ros2 run`` would
start the same executables):

1. ``mavlink_vehicle_sim`` on ``udpin:127.0.0.1:0`` (it reports the port it got);
2. ``mavlink_bridge`` with ``udpout:127.0.0.1:<port>``, ``offboard_on_start`` and
   ``arm_on_start`` (a simulated vehicle: no human to press the button);
3. ``reference`` and ``controller`` (the real-time flight: wall clock, no ``/clock``);
4. ``recorder`` into ``<output>/bag``.

The bridge stamps odometry with flight time (0 when OFFBOARD is accepted) and the simulated
vehicle starts the scenario's disturbance clock at the same instant, so the phases and metrics
mean what they mean in the batch simulator. ``run_flight`` waits for the offboard switch, flies
the scenario's duration, stops the children (SIGINT, then SIGTERM) and computes the metrics
from the bag. ``python -m anfitsmc_ros.mavlink.flight --output DIR`` does all of it.
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

from anfitsmc_ros.core.scenario import load_scenario
from anfitsmc_ros.nodes import scenario_path

OFFBOARD_LINE = 'offboard mode accepted: flight time 0'


def child_specs(port: int, scenario: str = 'paper', controller: str = 'anfitsmc',
                mode: str = 'attitude', output_dir: str | Path | None = None,
                profile: str = 'px4') -> list[dict]:
    """The processes of a MAVLink flight, as ``{'name', 'argv'}`` (the vehicle sim excluded:
    it comes first, see :func:`vehicle_sim_spec`, because its port feeds the bridge's)."""
    py = sys.executable
    specs = [
        {'name': 'mavlink_bridge', 'argv': [
            py, '-m', 'anfitsmc_ros.nodes.mavlink_bridge', '--ros-args',
            '-p', f'connection:=udpout:127.0.0.1:{port}', '-p', 'offboard_on_start:=true',
            '-p', 'arm_on_start:=true', '-p', f'setpoint.mode:={mode}',
            '-p', f"autopilot:={profile}"]},
        {'name': 'reference', 'argv': [
            py, '-m', 'anfitsmc_ros.nodes.reference', '--ros-args', '-p', f'scenario:={scenario}']},
        {'name': 'controller', 'argv': [
            py, '-m', 'anfitsmc_ros.nodes.controller', '--ros-args',
            '-p', f'controller_type:={controller}']},
    ]
    if output_dir is not None:
        from anfitsmc_ros.bag import flight_info, recorder_parameters
        info = flight_info(load_scenario(scenario_path(scenario)), controller)
        specs.append({'name': 'recorder', 'argv': [
            py, '-m', 'anfitsmc_ros.nodes.recorder', '--ros-args',
            '-p', f'output_dir:={Path(output_dir) / "bag"}', *recorder_parameters(info)]})
    return specs


def vehicle_sim_spec(scenario: str = 'paper', profile: str = 'px4') -> dict:
    """The simulated vehicle on a free loopback UDP port."""
    return {'name': 'mavlink_vehicle_sim', 'argv': [
        sys.executable, '-m', 'anfitsmc_ros.mavlink.vehicle_sim',
        '--connection', 'udpin:127.0.0.1:0', '--scenario', scenario, '--profile', profile]}


class _Child:
    def __init__(self, spec: dict, env: dict, log_dir: Path):
        self.name = spec['name']
        self.log_path = log_dir / f'{self.name}.log'
        self.lines: list[str] = []
        self.proc = subprocess.Popen(spec['argv'], env=env, stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, text=True, bufsize=1)
        self._log = self.log_path.open('w', encoding='utf-8')
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            self.lines.append(line.rstrip('\n'))
            self._log.write(line)
            self._log.flush()

    def wait_line(self, predicate, timeout_s: float) -> str | None:
        end = time.monotonic() + timeout_s
        seen = 0
        while time.monotonic() < end:
            while seen < len(self.lines):
                line = self.lines[seen]
                seen += 1
                if predicate(line):
                    return line
            if self.proc.poll() is not None and seen >= len(self.lines):
                return None
            time.sleep(0.02)
        return None

    def stop(self, timeout_s: float = 5.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.proc.terminate()
                try:
                    self.proc.wait(timeout_s)
                except subprocess.TimeoutExpired:
                    self.proc.kill()
                    self.proc.wait()
        self._reader.join(timeout=2.0)
        self._log.close()
        return self.proc.returncode


class FlightError(RuntimeError):
    """A child failed or the flight could not start; the message names which and why."""


def run_flight(output_dir: str | Path, scenario: str = 'paper', controller: str = 'anfitsmc',
               mode: str = 'attitude', profile: str = 'px4', env: dict | None = None,
               duration_s: float | None = None, record: bool = True) -> dict:
    """Fly one scenario through MAVLink in real time; returns ``{'metrics': [...], ...}``.

    Writes ``<output>/bag`` (when ``record``), one log per child and ``metrics.json``.
    """
    output_dir = Path(output_dir)
    output_dir.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ if env is None else env)
    env['PYTHONUNBUFFERED'] = '1'
    loaded = load_scenario(scenario_path(scenario))
    duration_s = loaded.duration_s if duration_s is None else duration_s
    children: list[_Child] = []
    try:
        sim = _Child(vehicle_sim_spec(scenario, profile), env, output_dir)
        children.append(sim)
        line = sim.wait_line(lambda text: '"listening"' in text, 30.0)
        if line is None:
            raise FlightError(f'mavlink_vehicle_sim did not start: see {sim.log_path}')
        port = json.loads(line)['port']
        specs = child_specs(port, scenario, controller, mode, output_dir if record else None,
                            profile)
        for spec in specs[::-1] if record else specs:   # recorder first: it misses nothing
            children.append(_Child(spec, env, output_dir))
        bridge = next(c for c in children if c.name == 'mavlink_bridge')
        if bridge.wait_line(lambda text: OFFBOARD_LINE in text, 60.0) is None:
            raise FlightError(f'the bridge never reached OFFBOARD: see {bridge.log_path}')
        end = time.monotonic() + duration_s + 0.2
        while time.monotonic() < end:
            for child in children:
                if child.proc.poll() is not None:
                    raise FlightError(f'{child.name} exited with {child.proc.returncode} '
                                      f'during the flight: see {child.log_path}')
            time.sleep(0.1)
    finally:
        # controller and bridge first (the bridge's stale-setpoint failsafe then lands the
        # vehicle), the recorder last so it holds every message.
        order = {'controller': 0, 'reference': 1, 'mavlink_bridge': 2, 'mavlink_vehicle_sim': 3,
                 'recorder': 4}
        codes = {c.name: c.stop() for c in sorted(children, key=lambda c: order.get(c.name, 9))}
    result = {'scenario': loaded.name, 'controller': controller, 'mode': mode, 'profile': profile,
              'exit_codes': codes}
    if record:
        from anfitsmc_ros.bag import read_flight_log
        from anfitsmc_ros.core.metrics import compute_metrics
        log = read_flight_log(output_dir / 'bag')
        phases = [(a, min(b, duration_s)) for a, b in loaded.phases if a < duration_s]
        result['metrics'] = _plain(compute_metrics(log, phases))
    (output_dir / 'metrics.json').write_text(json.dumps(result, indent=2))
    return result


def _plain(value):
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if hasattr(value, 'tolist'):
        return value.tolist()
    return value


def main(argv: list[str] | None = None) -> int:
    """``python -m anfitsmc_ros.mavlink.flight --output DIR``: one flight through MAVLink."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--output', required=True, help='directory for the bag, logs, metrics')
    parser.add_argument('--scenario', default='paper')
    parser.add_argument('--controller', default='anfitsmc')
    parser.add_argument('--mode', default='attitude', choices=('attitude', 'rates', 'actuator'))
    parser.add_argument('--profile', default='px4', choices=('px4', 'ardupilot'))
    parser.add_argument('--duration', type=float, default=None, help='override the scenario duration (s)')
    args = parser.parse_args(argv)
    try:
        result = run_flight(args.output, args.scenario, args.controller, args.mode, args.profile,
                            duration_s=args.duration)
    except FlightError as err:
        print(f'flight failed: {err}', file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130
    for phase in result.get('metrics', []):
        print(f"[{phase['start_s']:5.1f}, {phase['end_s']:5.1f}) s  position RMSE "
              f"{phase['rmse_position_m']:.3f} m  max {phase['max_position_error_m']:.3f} m")
    failed = {name: code for name, code in result['exit_codes'].items() if code not in (0, -2, 130)}
    if failed:
        print(f'children failed: {failed}', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
