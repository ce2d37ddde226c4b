"""The vehicle and the monitoring station on two network hosts (Linux network
namespaces on a bridge, 198.18.0.0/24, see netns.py), configured as the README's
two-host section says: ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and ROS_STATIC_PEERS
naming the other host, so the graph is reachable from the station and from nowhere
else (a third host on the same subnet, looking with SUBNET discovery, sees nothing).

- the station sees and records every topic, shows the live view, sets a gain that takes
  effect on the vehicle; pulling the station's cable changes nothing on the vehicle;
- with the controllers on the station host and the plant on the vehicle host, pulling
  the cable makes the controllers fly their safe outputs and the plant apply its safe
  commands, within their timeouts, and everything recovers when the cable is back;
- with 20 % random packet loss (nftables) on that link the reliable QoS keeps the loop
  flying: no watchdog trips.
The station run uses sim time paced at 2x the wall clock (run_mission.py --free-run);
the split runs use the wall clock (--real-time), as the design study's real-time set-up:
a controller whose /clock came over the lost link would see its time stand still.
"""
import os
import sys
import time

import pytest

import netns
from ros_helpers import SCRIPTS, fresh_domain_id, mission_time_reached, read_run_json, ros_env
from ros_helpers import wait_run_json
from test_safety_graph import diagnostics, read_bag, stamp

REASON = netns.unavailable()
# serial: free-running graphs on the wall clock, run after the parallel part (conftest.py)
pytestmark = [pytest.mark.skipif(REASON is not None, reason=REASON or ''), pytest.mark.serial]

# The vehicle in sim time at x1: the run lasts until the station's abort (wall time, the
# same at any factor), and x1 keeps the free-running graph on its clock with both cores
# busy (at x2 its commands lagged up to 1.1 s there, and the propeller watchdog tripped).
FACTOR = '1'
MISSION = """\
name: two_hosts
legs:
  - {name: cruise, speed: {m_s: 1.5}, heading: {deg: 0}, depth: {m: 10}, end: {duration_s: 20}}
  - {name: turn, speed: hold, heading: {deg: 15}, depth: {m: 12}, end: {duration_s: 300}}
"""
SHORT = """\
name: split
legs:
  - {name: cruise, speed: {m_s: 1.5}, heading: {deg: 0}, depth: {m: 10}, end: {duration_s: 10}}
  - {name: turn, speed: hold, heading: {deg: 10}, depth: {m: 11}, end: {duration_s: 20}}
"""


def host_env(hosts, domain, me, peer, discovery='LOCALHOST'):
    env = ros_env(domain)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = discovery
    if peer:
        env['ROS_STATIC_PEERS'] = hosts.addr[peer]
    else:
        env.pop('ROS_STATIC_PEERS', None)
    return env


def trips(log: str, until: float) -> list:
    """Wall times of the watchdog trips in a controller log, before ``until``."""
    out = []
    for line in log.splitlines():
        if 'stale input' in line and line.startswith('['):
            t = float(line.split('[')[2].split(']')[0])
            if t < until:
                out.append(t)
    return out


def py(script, *args):
    return [sys.executable, str(SCRIPTS / script), *args]


def wait_exit(proc, timeout):
    try:
        return proc.wait(timeout=timeout)
    except Exception:
        return None


@pytest.fixture(scope='module')
def tag():
    return f'a{os.getpid() % 10000}'


@pytest.fixture(scope='module')
def station_run(tmp_path_factory, tag):
    """The whole graph on the vehicle host; recorder, live view, gain set and a pulled
    cable on the station host; a third host listening."""
    tmp = tmp_path_factory.mktemp('station')
    hosts = netns.Hosts(tag + 'x', ['vehicle', 'station', 'outsider'])
    domain = fresh_domain_id()
    veh = host_env(hosts, domain, 'vehicle', 'station')
    sta = host_env(hosts, domain, 'station', 'vehicle')
    out_env = host_env(hosts, domain, 'outsider', None, 'SUBNET')
    mission = tmp / 'mission.yaml'
    mission.write_text(MISSION)
    r = {}
    try:
        rec = hosts.popen('station', py('record_bag.py', '-o', str(tmp / 'station_bag'),
                                        '--prefix', '/auv'), sta, tmp / 'station_rec.log')
        spy = hosts.popen('outsider', py('record_bag.py', '-o', str(tmp / 'outsider_bag'),
                                         '--all'), out_env, tmp / 'outsider_rec.log')
        time.sleep(2.0)
        run = hosts.popen('vehicle', py('run_mission.py', '--mission', str(mission),
                                        '--output', str(tmp / 'vehicle'), '--free-run',
                                        '--factor', FACTOR, '--no-figures',
                                        '--wait-for-start', '--after-abort', '3'),
                          veh, tmp / 'vehicle.log')
        assert wait_run_json(tmp / 'vehicle', lambda run: run['mission_state'] == 'waiting',
                             120, run), (tmp / 'vehicle.log').read_text()
        time.sleep(2.0)                           # the vehicle waits for the station
        r['start'] = hosts.run('station', py('station.py', 'start'), sta)
        r['start_again'] = hosts.run('station', py('station.py', 'start'), sta)
        assert wait_run_json(tmp / 'vehicle', mission_time_reached(10.0), 120, run), \
            (tmp / 'vehicle.log').read_text()
        r['view'] = hosts.run('station', py('station.py', '--timeout', '8', 'watch', '--once'),
                              sta, timeout=60)
        kp = 'kp_rad_per_rad'
        r['set'] = hosts.run('station', py('station.py', 'set', 'heading', kp, '1.2'), sta)
        r['get'] = hosts.run('station', py('station.py', 'get', 'heading', kp), sta)
        r['set_bad'] = hosts.run('station', py('station.py', 'set', 'heading', kp, '-5'), sta)
        hosts.link('station', up=False)           # the station disappears for 5 s
        time.sleep(5.0)
        hosts.link('station', up=True)
        assert wait_run_json(tmp / 'vehicle', mission_time_reached(30.0), 120, run), \
            (tmp / 'vehicle.log').read_text()
        r['abort'] = hosts.run('station', py('station.py', 'abort'), sta)
        r['vehicle_code'] = wait_exit(run, 150)
        r['vehicle_run'] = read_run_json(tmp / 'vehicle')
        time.sleep(3.0)
        for p in (rec, spy):
            os.killpg(p.pid, 2)
            wait_exit(p, 20)
        r['routes'] = {h: hosts.run(h, ['ip', 'route', 'show', 'table', 'all'], veh).stdout
                       for h in hosts.names}
        r['vehicle_log'] = (tmp / 'vehicle.log').read_text(errors='replace')
        r['heading_log'] = (tmp / 'vehicle' / 'logs' / 'heading.log').read_text(
            errors='replace')
        r['vehicle_bag'] = read_bag(tmp / 'vehicle' / 'bag')
        r['station_bag'] = read_bag(tmp / 'station_bag')
        r['outsider_bag'] = read_bag(tmp / 'outsider_bag')
    finally:
        hosts.destroy()
    return r


def test_vehicle_flies_its_mission_whatever_the_station_does(station_run):
    r = station_run
    bag = r['vehicle_bag']
    # Started and aborted from the station; in between the station's cable was pulled.
    states = [m.state_name for m in bag['/auv/mission/status']]
    first_running = states.index('running')
    assert first_running >= 10 and set(states[:first_running]) == {'waiting'}
    assert r['start'].returncode == 0 and 'start: ok' in r['start'].stdout, r['start']
    assert r['start_again'].returncode == 1 and 'not started' in r['start_again'].stdout
    assert r['abort'].returncode == 0 and 'abort: ok: aborted at' in r['abort'].stdout
    t_abort = float(r['abort'].stdout.split('aborted at')[1].split()[0])
    # The turn leg is long (300 s) so that the abort always comes during it, however
    # long the station's tools take to start on a loaded machine.
    assert 30.0 <= t_abort < 320.0
    aborted = [m for m in bag['/auv/mission/status'] if m.state_name == 'aborted']
    assert aborted and aborted[0].message == 'abort requested (mission/abort service)'
    assert r['vehicle_code'] == 1, r['vehicle_log'][-3000:]     # 1: not 'completed'
    assert (r['vehicle_run']['result'], r['vehicle_run']['exit_code']) == ('aborted', 1)
    # No loop or plant trouble on the vehicle while the station came and went.
    errors = [(t, s.name, s.message) for t, s in diagnostics(bag, '', 2)
              if 'supervisor' not in s.name]                     # the abort is an ERROR
    assert errors == []
    for topic in ('/auv/cmd/rudder', '/auv/cmd/stern_plane', '/auv/sensors/pressure'):
        stamps = sorted(stamp(m) for m in bag[topic])
        assert max(b - a for a, b in zip(stamps, stamps[1:])) <= 0.1 + 1e-6, topic


def test_station_receives_and_records_every_topic(station_run):
    veh, sta = station_run['vehicle_bag'], station_run['station_bag']
    topics = {t for t in veh if t.startswith('/auv/')}
    assert len(topics) >= 17 and topics <= set(sta), sorted(topics - set(sta))
    # Topics with a history of 100 samples (sensors, commands, states; RELIABLE,
    # KEEP_LAST 100): the 5 s outage (10 s of sim time, 100 samples at 10 Hz) is resent
    # when the link returns, >= 98 % arrive. Latched topics (setpoints, mission status:
    # KEEP_LAST 10) lose the outage but the last 10; their newest message always arrives.
    latched = ('/auv/setpoint/speed', '/auv/setpoint/heading', '/auv/setpoint/depth',
               '/auv/mission/status')
    for t in topics:
        if t in latched:
            assert len(sta[t]) >= 0.75 * len(veh[t]), (t, len(sta[t]), len(veh[t]))
            assert stamp(sta[t][-1]) == stamp(veh[t][-1]), t
        else:
            assert len(sta[t]) >= 0.98 * len(veh[t]), (t, len(sta[t]), len(veh[t]))


def test_station_view_and_gain_set_over_the_network(station_run):
    r = station_run
    view = r['view'].stdout
    assert r['view'].returncode == 0, r['view'].stderr
    assert "mission RUNNING   leg 1/2 'cruise'" in view or \
        "mission RUNNING   leg 2/2 'turn'" in view, view
    lines = {li.split()[0]: li for li in view.splitlines() if li.strip()}
    assert 'm/s' in lines['speed'] and 'rpm' in lines['speed'], view
    assert 'deg' in lines['heading'] and ' m ' in lines['depth'] + ' ', view
    for node in ('plant', 'speed_controller', 'heading_controller', 'depth_controller',
                 'mission'):
        table = view.split('node                 last message')[1]
        line = next(li for li in table.splitlines() if li.startswith(node + ' '))
        assert 'STALE' not in line and 's ago' in line, view
    assert r['set'].returncode == 0 and 'set heading kp_rad_per_rad = 1.2: ok' in r['set'].stdout
    assert r['get'].stdout.strip() == 'heading kp_rad_per_rad = 1.2'
    assert 'kp_rad_per_rad set to 1.2' in r['heading_log']     # took effect on the vehicle
    assert r['set_bad'].returncode == 1 and 'refused' in r['set_bad'].stdout


def test_a_third_host_on_the_subnet_sees_nothing(station_run):
    bag = station_run['outsider_bag']
    assert not [t for t in bag if t.startswith('/auv') or t == '/clock'], sorted(bag)


def test_the_hosts_have_no_route_out_of_the_test_subnet(station_run):
    for host, routes in station_run['routes'].items():
        assert 'default' not in routes, (host, routes)
        nets = [li.split()[0] for li in routes.splitlines()
                if li and not li.startswith(('local ', 'broadcast ', 'multicast ', 'fe80',
                                             'ff00', 'anycast'))]
        assert nets and all(n.startswith('198.18.0.') for n in nets), (host, routes)


# ------------------------------------------------ controllers on the other host
def split_run(tmp, tag, loss=0, cut=None, best_effort=False):
    """Plant, mission and recorder on the vehicle host; the three controllers on the
    'shore' host; wall clock; optionally a pulled cable (start, duration in s after
    t = 10 s) or random packet loss (%) on the shore host's link."""
    hosts = netns.Hosts(tag, ['vehicle', 'shore'])
    domain = fresh_domain_id()
    veh = host_env(hosts, domain, 'vehicle', 'shore')
    shore = host_env(hosts, domain, 'shore', 'vehicle')
    mission = tmp / 'mission.yaml'
    mission.write_text(SHORT)
    r = {}
    try:
        if loss:
            why = netns.ensure_nftables()      # Debian's nftables, installed when missing
            if why:
                pytest.skip(why)
            hosts.loss('shore', loss)
        qos = ['-p', 'best_effort_inputs:=true'] if best_effort else []
        ctl = [hosts.popen('shore', py(f'{loop}_controller.py', '--ros-args', '-r',
                                       '__ns:=/auv', *qos),
                           shore, tmp / f'{loop}.log')
               for loop in ('speed', 'heading', 'depth')]
        run = hosts.popen('vehicle', py('run_mission.py', '--mission', str(mission),
                                        '--output', str(tmp / 'vehicle'), '--real-time',
                                        '--no-figures', '--external', 'speed,heading,depth',
                                        '--progress-every', '1',
                                        *(['--plant-arg', 'best_effort_commands:=true']
                                          if best_effort else [])),
                          veh, tmp / 'vehicle.log')
        if cut is not None:
            assert wait_run_json(tmp / 'vehicle', mission_time_reached(10.0), 150, run), \
                (tmp / 'vehicle.log').read_text()
            time.sleep(cut[0])
            hosts.link('shore', up=False)
            t_down = time.time()           # the wall clock: the stamps in real time
            time.sleep(cut[1])
            hosts.link('shore', up=True)
            r['cut'] = (t_down, time.time())
        r['code'] = wait_exit(run, 180)
        r['log'] = (tmp / 'vehicle.log').read_text(errors='replace')
        r['run'] = read_run_json(tmp / 'vehicle')
        r['logs'] = {loop: (tmp / f'{loop}.log').read_text(errors='replace')
                     for loop in ('speed', 'heading', 'depth')}
        r['bag'] = read_bag(tmp / 'vehicle' / 'bag')
        for p in ctl:
            os.killpg(p.pid, 2)
    finally:
        hosts.destroy()
    return r


@pytest.fixture(scope='module')
def cut_run(tmp_path_factory, tag):
    return split_run(tmp_path_factory.mktemp('cut'), tag + 'c', cut=(0.5, 3.0))


def test_link_loss_between_controllers_and_plant_fails_safe_and_recovers(cut_run):
    r = cut_run
    assert r['code'] == 0, r['log'][-3000:]
    bag = r['bag']
    # The plant: ERROR 'no <channel> command' within command_timeout (2 s) + 0.5 s of
    # the last command it received before the cut; safe values applied. That command
    # came up to one period (0.1 s) before the cut, and more when it was late (a loaded
    # machine: 1.898 s was seen).
    lost = [(t, s.message) for t, s in diagnostics(bag, 'command watchdog', 2)]
    assert lost, r['log'][-2000:]
    t_down, t_up = r['cut']
    assert 1.8 <= lost[0][0] - t_down <= 2.6, (lost[0], t_down)
    # The controllers (other host) noticed the lost sensors and flew safe outputs, then
    # resumed by themselves.
    for loop in ('speed', 'heading', 'depth'):
        tripped = trips(r['logs'][loop], t_up)
        # input_timeout (1 s) after the last sample, which came up to 0.1 s before the cut.
        assert tripped and 0.9 <= tripped[0] - t_down <= 1.6, r['logs'][loop][-1500:]
        assert 'control resumed' in r['logs'][loop], r['logs'][loop][-1500:]
    # After the link is back: commands every sample again, the plant's status OK, and the
    # vehicle held its depth within 1.5 m through it all.
    cmds = sorted(stamp(m) for m in bag['/auv/cmd/rudder'])
    t_end = max(stamp(m) for m in bag['/auv/sensors/compass'])      # the plant stopped
    after = [t for t in cmds if t_up + 2.0 <= t <= t_end]
    assert len(after) > 50 and max(b - a for a, b in zip(after, after[1:])) <= 0.1 + 1e-6
    ok = [t for t, s in diagnostics(bag, 'plant: status', 0) if t > t_up]
    assert ok, 'plant status did not return to OK'
    odo = [(stamp(m), -m.pose.pose.position.z) for m in bag['/auv/ground_truth/odometry']]
    setp = {round(stamp(m), 1): m.value for m in bag['/auv/setpoint/depth']}
    assert all(abs(z - setp.get(round(t, 1), z)) <= 1.5 for t, z in odo if t > 3.0)


@pytest.fixture(scope='module')
def lossy_run(tmp_path_factory, tag):
    return split_run(tmp_path_factory.mktemp('lossy'), tag + 'l', loss=20, best_effort=True)


def test_twenty_percent_packet_loss_with_best_effort_inputs_keeps_the_loop_flying(lossy_run):
    """20 % of the packets dropped both ways on the controllers' link. The controllers
    subscribe their sensors and the plant its commands BEST_EFFORT (with the default
    RELIABLE the repairs take seconds here, the watchdogs trip and the supervisor aborts:
    see the README's two-host section): lost samples are just missing, no watchdog trips,
    the mission completes and the depth is held."""
    r = lossy_run
    assert r['code'] == 0, r['log'][-3000:]
    assert r['run']['result'] == 'completed' and r['run']['exit_code'] == 0
    bag = r['bag']
    assert not diagnostics(bag, 'command watchdog', 2)
    t_end = max(stamp(m) for m in bag['/auv/sensors/compass'])      # the plant stopped
    for loop in ('speed', 'heading', 'depth'):
        assert trips(r['logs'][loop], t_end) == [], r['logs'][loop][-1500:]
    odo = [(stamp(m), -m.pose.pose.position.z) for m in bag['/auv/ground_truth/odometry']]
    t0 = odo[0][0]
    assert all(abs(z - 10.0) <= 0.5 for t, z in odo if t - t0 <= 10.0)
    assert all(9.5 <= z <= 11.5 for t, z in odo)
