#!/usr/bin/env python3
"""Monitoring station: a live terminal view of the vehicle, and tuning / mission
commands, over the network (plain rclpy; run it on the station host, see the README's
two-host section for the environment both hosts need).

    python3 scripts/station.py                         # live view, refreshed in place
    python3 scripts/station.py watch --once            # one frame, then exit
    python3 scripts/station.py set heading kp_rad_per_rad 1.2   # set a controller gain
    python3 scripts/station.py get heading kp          # read it back from the vehicle
    python3 scripts/station.py abort                   # abort the mission (surface)
    python3 scripts/station.py start                   # start a mission waiting for it

The view: mission leg and state; depth, heading and speed with their setpoints; fin
and propeller commands; saturation and safe-output flags; the newest /diagnostics
status of every node; the age of the last message from each node (plant: sensors,
controllers: their commands, mission: its status), on the station's wall clock. A node
whose last message is older than --stale s is shown STALE. Exit codes: 0 done,
1 refused by the vehicle, 2 bad arguments (also a parameter the controller does not have,
or a value not of its type) or the vehicle not reachable.
"""
from __future__ import annotations

import argparse
import math
import sys
import time

import _auv_env

_auv_env.ensure()

RAD_S_TO_RPM = 60.0 / (2.0 * math.pi)
LOOPS = ('speed', 'heading', 'depth')
NODES = ('plant', 'speed_controller', 'heading_controller', 'depth_controller', 'mission')
LEVELS = {0: 'OK', 1: 'WARN', 2: 'ERROR', 3: 'STALE'}


# --------------------------------------------------------------- the view (pure)
class VehicleView:
    """What the station knows, fed with messages (and their arrival times)."""

    def __init__(self):
        self.status = None
        self.states = {}
        self.commands = {}
        self.last_seen = {}          # node -> wall time of its last message
        self.diagnostics = {}        # status name -> (level, message, wall time)

    def seen(self, node: str, now: float):
        self.last_seen[node] = now

    def on_diagnostics(self, msg, now: float):
        for s in msg.status:
            level = s.level[0] if isinstance(s.level, (bytes, bytearray)) else int(s.level)
            self.diagnostics[s.name] = (level, s.message, now)

    def render(self, now: float, stale_after: float = 2.0, width: int = 100) -> str:
        lines = []
        s = self.status
        if s is None:
            lines.append('mission: no status yet')
        else:
            lines.append(f'mission {s.state_name.upper():<9} leg {s.leg_index + 1}/{s.leg_count} '
                         f'{s.leg_name!r}  t = {s.mission_time:.1f} s  '
                         f'(in leg {s.time_in_leg:.1f} s)')
            if s.message:
                lines.append(f'  {s.message}'[:width])
        lines.append('')
        lines.append(f"{'loop':<8}{'measured':>12}{'setpoint':>12}{'error':>10}"
                     f"{'command':>14}  flags")
        fmt = {'speed': (1.0, 'm/s', RAD_S_TO_RPM, 'rpm'),
               'heading': (180 / math.pi, 'deg', 180 / math.pi, 'deg'),
               'depth': (1.0, 'm', 180 / math.pi, 'deg')}
        channel = {'speed': 'propeller', 'heading': 'rudder', 'depth': 'stern_plane'}
        for loop in LOOPS:
            k, unit, kc, cunit = fmt[loop]
            st = self.states.get(loop)
            cmd = self.commands.get(channel[loop])
            c = f'{cmd * kc:9.1f} {cunit}' if cmd is not None else '        -'
            if st is None:
                lines.append(f'{loop:<8}{"-":>12}{"-":>12}{"-":>10}{c:>14}')
                continue
            flags = []
            if not st.active:
                flags.append('SAFE OUTPUT')
            if st.saturated:
                flags.append('SAT')
            m = f'{st.measurement * k:8.2f} {unit}' if math.isfinite(st.measurement) else '-'
            sp = f'{st.setpoint * k:8.2f} {unit}' if math.isfinite(st.setpoint) else '-'
            e = f'{st.error * k:8.2f}' if math.isfinite(st.error) else '-'
            lines.append(f'{loop:<8}{m:>12}{sp:>12}{e:>10}{c:>14}  {" ".join(flags)}')
        lines.append('')
        lines.append('node                 last message   diagnostics')
        for node in NODES:
            t = self.last_seen.get(node)
            age = f'{now - t:6.1f} s ago' if t is not None else '        never'
            stale = t is None or now - t > stale_after
            diag = [(n, v) for n, v in sorted(self.diagnostics.items())
                    if n.split(':')[0].strip() == node]
            text = '; '.join(f'{LEVELS.get(lv, lv)} {n.split(":", 1)[-1].strip()}: {msg}'
                             for n, (lv, msg, _) in diag) or '-'
            lines.append(f'{node:<20} {age}{" STALE" if stale else "      "}  {text}'[:width])
        return '\n'.join(lines)


# ------------------------------------------------------------------ ROS side
class Station:
    def __init__(self, namespace: str):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import FluidPressure
        from utm_auv_msgs.msg import ControllerState, FinCommand, MissionStatus, PropellerCommand
        from utm_auv_common.dds import apply_profile
        apply_profile()
        rclpy.init()
        self.rclpy = rclpy
        self.ns = namespace.rstrip('/')
        self.node = rclpy.create_node('station')
        from rclpy.executors import SingleThreadedExecutor
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.view = VehicleView()
        reliable = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        latched = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        n = self.node
        v = self.view

        def now():
            return time.monotonic()
        n.create_subscription(MissionStatus, f'{self.ns}/mission/status', lambda m: (
            setattr(v, 'status', m), v.seen('mission', now())), latched)
        for loop in LOOPS:
            n.create_subscription(ControllerState, f'{self.ns}/control/{loop}/state',
                                  lambda m, lp=loop: v.states.__setitem__(lp, m), reliable)
        n.create_subscription(PropellerCommand, f'{self.ns}/cmd/propeller', lambda m: (
            v.commands.__setitem__('propeller', m.angular_velocity),
            v.seen('speed_controller', now())), reliable)
        for ch, node in (('rudder', 'heading_controller'), ('stern_plane', 'depth_controller')):
            n.create_subscription(FinCommand, f'{self.ns}/cmd/{ch}', lambda m, c=ch, nd=node: (
                v.commands.__setitem__(c, m.angle), v.seen(nd, now())), reliable)
        n.create_subscription(FluidPressure, f'{self.ns}/sensors/pressure',
                              lambda m: v.seen('plant', now()), reliable)
        n.create_subscription(DiagnosticArray, '/diagnostics',
                              lambda m: v.on_diagnostics(m, now()), reliable)

    def spin(self, seconds: float):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=max(0.0, min(0.05, end - time.monotonic())))

    def call(self, srv_type, name: str, request, timeout: float):
        client = self.node.create_client(srv_type, name)
        if not client.wait_for_service(timeout_sec=timeout):
            raise TimeoutError(f'service {name} not reachable within {timeout:g} s')
        future = client.call_async(request)
        end = time.monotonic() + timeout
        while not future.done() and time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.05)
        if not future.done():
            raise TimeoutError(f'service {name} did not answer within {timeout:g} s')
        return future.result()

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        self.rclpy.try_shutdown()


def parameter_value(text: str):
    """'1.2' -> 1.2, '3' -> 3, 'true' -> True (the types the controllers declare)."""
    if text.lower() in ('true', 'false'):
        return text.lower() == 'true'
    try:
        return int(text)
    except ValueError:
        return float(text)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--namespace', default='/auv')
    ap.add_argument('--timeout', type=float, default=10.0, help='s to wait for the vehicle')
    sub = ap.add_subparsers(dest='command')
    w = sub.add_parser('watch', help='live view (the default)')
    w.add_argument('--once', action='store_true', help='print one frame after --timeout s')
    w.add_argument('--period', type=float, default=0.5, help='refresh period, s')
    w.add_argument('--stale', type=float, default=2.0, help='a node silent this long is STALE')
    for name in ('set', 'get'):
        p = sub.add_parser(name, help=f'{name} a controller parameter')
        p.add_argument('loop', choices=LOOPS)
        p.add_argument('parameter')
        if name == 'set':
            p.add_argument('value')
    sub.add_parser('abort', help='abort the mission (the vehicle surfaces)')
    sub.add_parser('start', help='start a mission that waits for the station')
    args = ap.parse_args(argv)
    command = args.command or 'watch'
    station = Station(args.namespace)
    try:
        if command == 'watch':
            once = getattr(args, 'once', False)
            period = getattr(args, 'period', 0.5)
            stale = getattr(args, 'stale', 2.0)
            if once:
                station.spin(args.timeout)
                print(station.view.render(time.monotonic(), stale))
                return 0 if station.view.last_seen else 2
            while True:
                station.spin(period)
                # Clear the screen and draw from the top: the view refreshes in place.
                sys.stdout.write('\x1b[H\x1b[2J' + station.view.render(time.monotonic(), stale)
                                 + '\n')
                sys.stdout.flush()
        if command in ('set', 'get'):
            return parameter_command(station, args)
        from std_srvs.srv import Trigger
        r = station.call(Trigger, f'{station.ns}/mission/{command}', Trigger.Request(),
                         args.timeout)
        print(f'{command}: {"ok" if r.success else "refused"}: {r.message}')
        return 0 if r.success else 1
    except KeyboardInterrupt:
        return 0
    except TimeoutError as exc:
        print(f'station: {exc}', file=sys.stderr)
        return 2
    finally:
        station.close()


def typed_value(text: str, ptype: int):
    """The command-line text as a rcl_interfaces ParameterValue of the parameter's declared
    type (ParameterType), or raise ValueError saying what the text should be."""
    from rcl_interfaces.msg import ParameterType, ParameterValue
    pv = ParameterValue(type=ptype)
    if ptype == ParameterType.PARAMETER_BOOL:
        if text.lower() not in ('true', 'false'):
            raise ValueError('must be true or false')
        pv.bool_value = text.lower() == 'true'
    elif ptype == ParameterType.PARAMETER_INTEGER:
        try:
            pv.integer_value = int(text)
        except ValueError:
            raise ValueError('must be an integer') from None
    elif ptype == ParameterType.PARAMETER_DOUBLE:
        try:
            pv.double_value = float(text)      # '2' is sent as 2.0
        except ValueError:
            raise ValueError('must be a number') from None
    elif ptype == ParameterType.PARAMETER_STRING:
        pv.string_value = text
    else:
        raise ValueError('is an array or byte parameter: set it with ros2 param or a '
                         'parameter file')
    return pv


def _declared(station: Station, node: str, name: str, timeout: float):
    """The descriptor of parameter ``name`` of ``node``, or None when the node has no such
    parameter (rclpy answers a DescribeParameters of an undeclared name with nothing)."""
    from rcl_interfaces.srv import DescribeParameters
    r = station.call(DescribeParameters, f'{node}/describe_parameters',
                     DescribeParameters.Request(names=[name]), timeout)
    return r.descriptors[0] if r.descriptors else None


def _unknown(station: Station, node: str, command: str, name: str, timeout: float) -> int:
    from rcl_interfaces.srv import ListParameters
    r = station.call(ListParameters, f'{node}/list_parameters', ListParameters.Request(),
                     timeout)
    print(f'{command}: {node} has no parameter {name!r} (its parameters: '
          f'{", ".join(sorted(r.result.names))})', file=sys.stderr)
    return 2


def parameter_command(station: Station, args) -> int:
    """get / set one parameter of a controller. The name is checked against the node's
    declared parameters first (an unknown one: exit 2 with the names it has) and the
    value is sent in the declared type."""
    from rcl_interfaces.msg import Parameter
    from rcl_interfaces.srv import GetParameters, SetParameters
    from rclpy.parameter import parameter_value_to_python
    node = f'{station.ns}/{args.loop}_controller'
    descriptor = _declared(station, node, args.parameter, args.timeout)
    if descriptor is None:
        return _unknown(station, node, args.command, args.parameter, args.timeout)
    if args.command == 'get':
        r = station.call(GetParameters, f'{node}/get_parameters',
                         GetParameters.Request(names=[args.parameter]), args.timeout)
        if not r.values:
            return _unknown(station, node, 'get', args.parameter, args.timeout)
        print(f'{args.loop} {args.parameter} = {parameter_value_to_python(r.values[0])}')
        return 0
    try:
        pv = typed_value(args.value, descriptor.type)
    except ValueError as exc:
        print(f'set: {args.loop} {args.parameter} {exc}, got {args.value!r}', file=sys.stderr)
        return 2
    r = station.call(SetParameters, f'{node}/set_parameters', SetParameters.Request(
        parameters=[Parameter(name=args.parameter, value=pv)]), args.timeout)
    res = r.results[0]
    print(f'set {args.loop} {args.parameter} = {parameter_value_to_python(pv)}: '
          + ('ok' if res.successful else f'refused: {res.reason}'))
    return 0 if res.successful else 1


if __name__ == '__main__':
    sys.exit(main())
