"""Plant node: the ROS adapter of the simulated vehicle (plant_runtime.py).

Subscribes (relative names, under the node namespace or ``topic_namespace``):
  cmd/propeller (utm_auv_msgs/PropellerCommand), cmd/rudder, cmd/stern_plane,
  cmd/bow_planes (utm_auv_msgs/FinCommand)
Publishes (messages.py builds each one):
  sensors/compass (CompassHeading), sensors/gyro (sensor_msgs/Imu, FLU),
  sensors/inclinometer (Inclinometer), sensors/pressure (sensor_msgs/FluidPressure, Pa),
  sensors/dvl (DvlVelocity), sensors/propeller (PropellerSpeed),
  ground_truth/odometry (nav_msgs/Odometry, ENU/FLU), ground_truth/fins (FinAngles),
  /diagnostics, and /clock (rosgraph_msgs/Clock) in the sim modes: at every model step
  in 'sim', at every sensor instant in 'lockstep', never in 'realtime'.

What is here: parameters -> configuration (plant_config.py, read in one place), the time
modes, the DDS wiring (trusted command sources, stamps, publishers), the diagnostics.
Every decision about the vehicle and its sensors is the runtime's.

Time: the model advances in fixed steps of 1/integration_rate_hz on an integer
nanosecond time base. time_mode 'realtime' paces the steps with the wall clock and
stamps with wall time (plant time + the wall time at the start); 'sim' stamps with plant
time from 0 and runs real_time_factor times faster than the wall clock (other nodes use
use_sim_time); 'lockstep' integrates past an instant only when every command due then
(lockstep_commands.<channel>) has arrived stamped with that instant, as fast as the
graph computes (see lockstep.py).

Safety and faults: with ``command_timeout`` > 0 a controlled channel without commands
for that long (plant time) is driven to its ``safe_commands.<channel>`` value (plant.py),
reported as an ERROR on /diagnostics until commands return (then an OK). Faults
(faults.py) come from the ``faults`` section of ``faults_file`` (a mission file, or any
YAML with that section) and at run time from the services ~/inject_fault
(utm_auv_msgs/srv/InjectFault: one entry of that format; at_s omitted = now) and
~/clear_faults (std_srvs/Trigger: end every active fault). Each fault start and end is
logged and reported on /diagnostics.

Parameters: declared from plant_config.PARAMETERS (type, unit, range; checked at start
and on every set). All are read-only but ``real_time_factor`` (in 'sim') and
``lockstep_timeout`` (in 'lockstep'); a set is checked in the on-set callback and
applied in the post-set callback. rclpy's use_sim_time cannot change either.
"""

from __future__ import annotations

import math
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import FluidPressure, Imu
from utm_auv_msgs.msg import (CompassHeading, DvlVelocity, FinAngles, FinCommand,
                              Inclinometer, PropellerCommand, PropellerSpeed)

from utm_auv_common import bounded_yaml
from utm_auv_common.message_source import TrustedSubscriber
from utm_auv_common.node_runtime import run_node
from utm_auv_common.stamps import stamp_ns
from utm_auv_common.parameters import declare, refusal
from utm_auv_common.qos import (ACK_QOS, CLOCK_QOS, COMMAND_QOS, COMMAND_QOS_BEST_EFFORT,
                                COMMAND_QOS_VOLATILE, SENSOR_QOS)
from utm_auv_common.trusted_sources import SourcePolicy, trusted_for, trusted_map

from . import messages
from .faults import FaultError, describe, parse_fault
from .lockstep import CommandBarrier
from .plant_config import (PARAMETERS, TOPICS, PlantConfig, load_environment,  # noqa: F401
                           load_faults)
from .plant_runtime import (COMMAND_LOST, COMMAND_RESTORED, FAULT_ENDED, FAULT_STARTED,
                            Instant)
from .vehicle_model import VehicleFileError

MESSAGE_TYPES = {'compass': CompassHeading, 'gyro': Imu, 'inclinometer': Inclinometer,
                 'pressure': FluidPressure, 'dvl': DvlVelocity, 'propeller': PropellerSpeed,
                 'odometry': Odometry, 'fins': FinAngles}
COMMAND_TYPES = {'propeller': PropellerCommand, 'rudder': FinCommand,
                 'stern_plane': FinCommand, 'bow_planes': FinCommand}
RATE_PARAMETER = PARAMETERS['real_time_factor'].ros_name
TIMEOUT_PARAMETER = PARAMETERS['lockstep_timeout'].ros_name
"""The two parameters a running plant takes, by their ROS names."""



class PlantNode(Node):
    def __init__(self, **kwargs):
        super().__init__('plant', **kwargs)
        cfg = self.config = PlantConfig.from_values(declare(self, PARAMETERS))
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._after_set_parameters)
        self.lockstep = cfg.lockstep
        self.sim_mode = cfg.sim_mode
        self.factor = cfg.real_time_factor
        self.duration_ns = cfg.duration_ns
        self.wait_for = cfg.wait_for
        self.runtime = cfg.runtime()
        self.plant = self.runtime.plant           # held commands, counts, state
        self.world_frame = cfg.world_frame
        self.base_frame = cfg.base_frame

        prefix = f'{cfg.topic_namespace}/' if cfg.topic_namespace else ''
        self.topic_names = dict(TOPICS)
        self.pubs = {key: self.create_publisher(MESSAGE_TYPES[key], prefix + topic, SENSOR_QOS)
                     for key, topic in TOPICS.items()}
        self.clock_pub = self.create_publisher(Clock, '/clock', CLOCK_QOS) \
            if self.sim_mode else None
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', SENSOR_QOS)
        # Lockstep: transient-local, so a command written before the match completed on
        # the controller's side still arrives (utm_auv_common.qos).
        cmd_qos = (COMMAND_QOS_BEST_EFFORT if cfg.best_effort_commands
                   else COMMAND_QOS if self.lockstep else COMMAND_QOS_VOLATILE)
        self.source_policy = SourcePolicy(
            trusted_map(list(cfg.command_sources), self.get_namespace()),
            max_rate_hz=cfg.max_command_rate_hz, burst=100.0)
        self.trusted = TrustedSubscriber(self, self.source_policy, self._on_source_report,
                                         clock=lambda: self.plant.time_ns * 1e-9)
        self.command_max_age_ns = cfg.command_max_age_ns
        self.refused_stamps = 0
        self.cmd_subs = {
            channel: self.trusted.subscribe(
                msg_type, 'cmd/' + channel, prefix + 'cmd/' + channel,
                lambda m, c=channel: self._on_trusted_command(c, m), cmd_qos)
            for channel, msg_type in COMMAND_TYPES.items()}

        from std_srvs.srv import Trigger
        from utm_auv_msgs.srv import InjectFault
        self.create_service(InjectFault, '~/inject_fault', self._on_inject_fault)
        self.create_service(Trigger, '~/clear_faults', self._on_clear_faults)
        self.max_lag = 0.0
        self.overruns = 0
        self.status_counts = {}
        self.status_every = int(round(1.0 / self.plant.dt))   # a status each 1 s of plant time
        self.last_warning = {}
        self.lag_warning = 0.5     # s of sim time: five control periods at 10 Hz
        self.barrier = None
        self.lockstep_timeout = cfg.lockstep_timeout
        if self.lockstep:
            self.barrier = CommandBarrier(dict(cfg.lockstep_divisors))
            self.wait_started = None
        # The recorder in the barrier: the newest instant it has acknowledged.
        ack_topic = cfg.recorder_ack_topic
        self.recorder_lag_ns = cfg.recorder_max_lag_ns
        self.recorder_acked_ns = -1 if ack_topic else None
        self.barrier_lost = set()        # lockstep channels whose publisher has gone
        self.cmd_publisher_seen = set()  # channels that have had a publisher
        self.recorder_wait_started = None
        self.recorder_waits = 0
        if ack_topic:
            self.create_subscription(Clock, ack_topic, self._on_recorder_ack, ACK_QOS)
        self.publishers_seen = None
        self.publishers_wait_start = None
        self.first_instant_timeout = cfg.wait_for_commands
        if self.lockstep:
            self.command_wait = tuple(self.barrier.divisors)
            self.command_wait_timeout = self.lockstep_timeout
        else:
            self.command_wait_timeout = cfg.wait_for_commands
            self.command_wait = self.plant.watched if self.command_wait_timeout > 0 else ()
        self.wall_start = None
        self.clock_started_unix_s = None
        self.node_up_unix_s = time.time()
        self.first_command_unix_s = {}   # channel -> wall time its first command arrived
        self.stamp_base_ns = 0
        # The main loop calls _on_tick at next_tick_time() (wall clock); not a ROS timer,
        # which the EventsExecutor of this rclpy sometimes never fires.
        self.tick_period = self._tick_period()
        self.done = False
        i = cfg.initial
        self.get_logger().info(
            f'plant: {cfg.vehicle.name}, {cfg.integration_rate_hz:g} Hz RK4, '
            f'time_mode={cfg.time_mode}' + (f' x{self.factor:g}' if self.sim_mode else '')
            + f', initial u={i.speed} m/s depth={i.depth} m; '
            f"topics under '{self.resolve_topic_name(prefix + 'sensors')}'")

    def _tick_period(self) -> float:
        return 0.05 if self.lockstep else max(self.plant.dt / self.factor, 0.002)

    # ------------------------------------------------------------ parameters
    def _on_set_parameters(self, params) -> SetParametersResult:
        """Run-time sets (the read-only ones rclpy refuses before this): checked here,
        all or nothing, applied by _after_set_parameters. use_sim_time, rclpy's own, may
        not change: the plant's clock and stamps follow time_mode, chosen at start."""
        for p in params:
            if p.name == 'use_sim_time' and self.has_parameter(p.name) \
                    and p.value != self.get_parameter(p.name).value:
                return SetParametersResult(successful=False, reason=(
                    f'use_sim_time cannot change at run time (it is '
                    f'{self.get_parameter(p.name).value}; the plant clock follows '
                    'time_mode, set at start)'))
        reason = refusal(PARAMETERS, params)
        if reason:
            return SetParametersResult(successful=False, reason=reason)
        mode = self.config.time_mode
        for p in params:
            used = {RATE_PARAMETER: 'sim', TIMEOUT_PARAMETER: 'lockstep'}.get(p.name)
            if used is not None and mode != used:
                return SetParametersResult(successful=False, reason=(
                    f'parameter {p.name} is used in time_mode {used} only (this plant '
                    f'runs {mode})'))
        return SetParametersResult(successful=True)

    def _after_set_parameters(self, params):
        for p in params:
            if p.name == RATE_PARAMETER:
                self._set_factor(float(p.value))
            elif p.name == TIMEOUT_PARAMETER:
                self.lockstep_timeout = self.command_wait_timeout = float(p.value)
            else:
                continue
            self.get_logger().info(f'{p.name} set to {p.value:g}')

    def _set_factor(self, factor: float):
        """A new pace: the wall clock is re-based so the plant goes on from where it is."""
        if self.wall_start is not None:
            now = time.monotonic()
            elapsed = now - self.wall_start
            self.wall_start = now - elapsed * self.factor / factor
        self.factor = factor
        self.tick_period = self._tick_period()

    # ------------------------------------------------------------ start
    def _subscribers_ready(self) -> bool:
        for key, pub in self.pubs.items():
            if pub.get_subscription_count() < self.wait_for[self.topic_names[key]]:
                return False
        if self.command_wait and not self._command_publishers_ready():
            return False
        return True

    def _command_publishers_ready(self) -> bool:
        """A command published before the plant's subscription is matched would be lost
        (lockstep) or the vehicle would run without control (the other modes), so wait
        until every channel in ``command_wait`` has a trusted publisher the graph names
        (then 0.5 s more for the match to complete both ways), or ``command_wait_timeout``
        has passed (missing ones are then reported: lockstep timeouts, or the command
        watchdog)."""
        now = time.monotonic()
        channels, timeout = self.command_wait, self.command_wait_timeout
        if self.publishers_seen is None:
            if all(self._trusted_publisher_known(c) for c in channels):
                self.publishers_seen = now
                self.cmd_publisher_seen.update(channels)
            else:
                if self.publishers_wait_start is None:
                    self.publishers_wait_start = now
                if now - self.publishers_wait_start < timeout:
                    return False
                missing = [c for c in channels if not self._trusted_publisher_known(c)]
                self.get_logger().error(f'{"lockstep: " if self.lockstep else ""}no trusted '
                                        f'publisher of {missing} commands after {timeout:g} '
                                        's: starting without')
                self.publishers_seen = now - 0.5
        return now - self.publishers_seen >= 0.5

    def _trusted_publisher_known(self, channel: str) -> bool:
        """``channel`` has a publisher whose node the graph names and the plant trusts
        for it (any named publisher when the channel has no trust entry): a command from
        a publisher not named yet would be held, and the vehicle would fly without it.
        Over a lossy link the node names come seconds after the publishers."""
        sub = self.cmd_subs[channel]
        if sub.get_publisher_count() == 0:
            return False
        allowed = trusted_for(self.source_policy.trusted, 'cmd/' + channel)
        return any(not allowed or name in allowed
                   for name in self.trusted.registry.publishers(sub.topic_name).values())

    # ------------------------------------------------------------ commands
    def _on_source_report(self, untrusted: bool, text: str):
        if untrusted:
            self.get_logger().error(text)
        else:
            self.get_logger().warning(text)
        self.diagnose(DiagnosticStatus.ERROR if untrusted else DiagnosticStatus.WARN,
                      'command sources', text, self._source_counts())

    def _on_trusted_command(self, channel: str, msg):
        """A command from a trusted publisher within its rate: used when its stamp is
        plausible."""
        reason = self._implausible_stamp(msg)
        if reason:
            self.refused_stamps += 1
            text = f'{channel} command refused: {reason}'
            now = time.monotonic()
            if now - self.last_warning.get('stamp ' + channel, -math.inf) >= 1.0:
                self.last_warning['stamp ' + channel] = now
                self.get_logger().warning(text)
                self.diagnose(DiagnosticStatus.WARN, 'commands', text,
                              {'refused_stamps': self.refused_stamps})
            return
        self._on_command(channel, msg)

    def _source_counts(self) -> dict:
        p = self.source_policy
        return {'untrusted_commands': sum(p.rejected.values()),
                'dropped_commands': sum(p.dropped.values()),
                'untrusted_publishers': '; '.join(p.untrusted_publishers) or 'none'}

    def _implausible_stamp(self, msg) -> str:
        """Why a command's stamp cannot be the stamp of a sample this plant published
        recently ('' when it can). Lockstep checks only the future side here: the barrier
        counts the stale ones."""
        t_ns = stamp_ns(msg)
        if self.wall_start is None:
            return ''               # before the clock starts nothing is applied anyway
        if self.barrier is not None:
            ref = self.barrier.waiting_for_ns if self.barrier.waiting_for_ns is not None \
                else self.plant.time_ns
            if t_ns > ref + self.command_max_age_ns:
                return (f'stamped {t_ns * 1e-9:.3f} s, more than command_max_age '
                        f'{self.command_max_age_ns * 1e-9:g} s after the instant being '
                        f'computed ({ref * 1e-9:.3f} s)')
            return ''
        now = self.stamp_base_ns + self.plant.time_ns
        if t_ns > now + self.plant.step_ns:
            return (f'stamped {t_ns * 1e-9:.3f} s, after the plant clock ({now * 1e-9:.3f} s): '
                    'no sample of that time exists yet')
        if not self.sim_mode and t_ns < now - self.command_max_age_ns:
            return (f'stamped {t_ns * 1e-9:.3f} s, more than command_max_age '
                    f'{self.command_max_age_ns * 1e-9:g} s before the plant clock '
                    f'({now * 1e-9:.3f} s)')
        return ''

    def _on_command(self, channel: str, msg):
        if channel not in self.first_command_unix_s:
            self.first_command_unix_s[channel] = time.time()
        value = msg.angular_velocity if channel == 'propeller' else msg.angle
        t_ns = stamp_ns(msg)
        if self.barrier is not None and channel in self.barrier.divisors:
            if not self.barrier.offer(channel, t_ns, value):
                self.get_logger().warning(
                    f'{channel} command stamped {t_ns * 1e-9:.3f} s is older than the '
                    f'instant being computed ({self.barrier.waiting_for_ns * 1e-9:.3f} s): '
                    'ignored', throttle_duration_sec=1.0)
            elif self.wall_start is not None:
                self._advance_lockstep()
            return
        self._check_lag(channel, t_ns)
        self._apply(channel, value, t_ns - self.stamp_base_ns)

    def _check_lag(self, channel: str, t_ns: int):
        """Free-running modes: warn when commands arrive computed from old samples (the
        graph does not keep up with the clock: lower real_time_factor or use lockstep)."""
        if t_ns == 0 or self.wall_start is None:
            return
        lag = (self.stamp_base_ns + self.plant.time_ns - t_ns) * 1e-9
        self.max_lag = max(self.max_lag, lag)
        if lag > self.lag_warning:
            self.get_logger().warning(
                f'{channel} command computed from samples {lag:.2f} s old: the graph is '
                'falling behind the clock (lower real_time_factor, or use lockstep)',
                throttle_duration_sec=5.0)

    def _apply(self, channel: str, value: float, plant_stamp_ns: int | None = None):
        result = self.runtime.set_command(channel, value, plant_stamp_ns)
        if not result.accepted or result.clipped:
            # At most one warning per channel and second (counts are in the summary).
            now = time.monotonic()
            if now - self.last_warning.get(channel, -math.inf) >= 1.0:
                self.last_warning[channel] = now
                self.get_logger().warning(result.reason)
                self.diagnose(DiagnosticStatus.WARN, 'commands', result.reason,
                              {'clipped_' + channel: self.plant.clipped_count[channel],
                               'rejected_' + channel: self.plant.rejected_count[channel]})

    # ------------------------------------------------------------ lockstep
    def _on_recorder_ack(self, msg: Clock):
        t_ns = msg.clock.sec * 1_000_000_000 + msg.clock.nanosec
        if self.recorder_acked_ns is not None and t_ns > self.recorder_acked_ns:
            self.recorder_acked_ns = t_ns
            if self.wall_start is not None and self.recorder_wait_started is not None:
                self._advance_lockstep()

    def _publishers_gone(self, channels) -> bool:
        """True when every one of these lockstep channels had a publisher and has none
        any more (its controller died): lockstep goes on without them, and the command
        watchdog drives them to their safe values, as in the other time modes. A channel
        that never had one is waited for (lockstep timeouts, counted)."""
        counts = {c: self.cmd_subs[c].get_publisher_count() for c in channels}
        self.cmd_publisher_seen.update(c for c, n in counts.items() if n > 0)
        if any(n > 0 or c not in self.cmd_publisher_seen for c, n in counts.items()):
            return False
        for c in channels:
            if c not in self.barrier_lost:
                self.barrier_lost.add(c)
                text = (f'lockstep: no {c} publisher any more: going on without its commands '
                        '(command watchdog)')
                self.get_logger().error(text)
                self.diagnose(DiagnosticStatus.ERROR, 'lockstep', text, {})
        return True

    def _recorder_behind(self, t_ns: int) -> bool:
        """True (and the wait timed) while the recorder has not acknowledged the instant
        recorder_max_lag before t_ns."""
        if self.recorder_acked_ns is None or self.recorder_acked_ns >= t_ns - self.recorder_lag_ns:
            self.recorder_wait_started = None
            return False
        if self.recorder_wait_started is None:
            self.recorder_wait_started = time.monotonic()
            self.recorder_waits += 1
        return True

    def _advance_lockstep(self):
        """Integrate as far as the commands received (and the recorder) allow."""
        b = self.barrier
        while not self.done:
            due = b.due(self.plant.step_index)
            t_ns = self.plant.time_ns
            if due:
                if b.waiting_for_ns != t_ns:    # commands stamped before t_ns are stale now
                    b.waiting_for_ns = t_ns
                    self.wait_started = time.monotonic()
                missing = b.missing(due, t_ns)
                if missing and not self._publishers_gone(missing):
                    return
                if self._recorder_behind(t_ns):
                    return
                for channel, value in b.take(due, t_ns).items():
                    self._apply(channel, value, t_ns)
            if self._duration_reached():
                return
            self._step_and_publish()

    def _duration_reached(self) -> bool:
        if self.duration_ns and self.plant.time_ns >= self.duration_ns and not self.done:
            self.done = True
            self.get_logger().info('duration reached: ' + self.summary())
            self.write_summary('duration')
        return self.done

    def _check_lockstep_timeout(self):
        b = self.barrier
        if b.waiting_for_ns is None or self.done:
            return
        if self.recorder_wait_started is not None and \
                time.monotonic() - self.recorder_wait_started >= self.lockstep_timeout:
            # A lost recorder is no reason to stop the vehicle: fly on without it.
            text = (f'lockstep: the recorder has acknowledged nothing after '
                    f'{self.recorder_acked_ns * 1e-9:.3f} s for {self.lockstep_timeout:g} s: '
                    'going on without waiting for it (the bag may be incomplete)')
            self.get_logger().error(text)
            self.diagnose(DiagnosticStatus.ERROR, 'lockstep', text,
                          {'recorder_acked_s': round(self.recorder_acked_ns * 1e-9, 3)})
            self.recorder_acked_ns = self.recorder_wait_started = None
            self._advance_lockstep()
            return
        # The first instant also waits for the graph's start-up: a controller's command
        # writer may match the plant's reader seconds after the clock started on a
        # loaded machine (its transient-local command then arrives); later instants
        # wait lockstep_timeout.
        timeout = self.lockstep_timeout if b.waiting_for_ns else \
            max(self.lockstep_timeout, self.first_instant_timeout)
        if time.monotonic() - self.wait_started < timeout:
            return
        due = b.due(self.plant.step_index)
        missing = b.missing(due, b.waiting_for_ns)
        for c in missing:
            b.timeouts[c] += 1
        text = (f'lockstep: no {", ".join(missing)} command stamped '
                f'{b.waiting_for_ns * 1e-9:.3f} s within {timeout:g} s: going on '
                f'with the last command (timeouts so far: {b.timeouts})')
        self.get_logger().error(text)
        self.diagnose(DiagnosticStatus.ERROR, 'lockstep', text,
                      {f'timeouts_{c}': n for c, n in b.timeouts.items()})
        for channel, value in b.take(due, b.waiting_for_ns).items():
            self._apply(channel, value, b.waiting_for_ns)
        if not self._duration_reached():
            self._step_and_publish()
            self._advance_lockstep()

    # ---------------------------------------------------------------- time
    def next_tick_time(self, now: float) -> float:
        """Monotonic time of the next _on_tick: in the paced modes the nominal wall time of
        the next integration step, so each sample is published when its stamp comes due
        (not up to a tick later); otherwise (waiting, lockstep) tick_period from now."""
        if self.lockstep or self.wall_start is None:
            return now + self.tick_period
        return self.wall_start + (self.plant.step_index + 1) * self.plant.dt / self.factor

    def tick(self):
        """node_runtime.run_node calls this at next_tick_time() (wall clock)."""
        self._on_tick()

    def _on_tick(self):
        now = time.monotonic()
        if self.wall_start is None:
            if not self._subscribers_ready():
                return
            self.wall_start = now
            self.clock_started_unix_s = time.time()
            self.stamp_base_ns = 0 if self.sim_mode else self.get_clock().now().nanoseconds
            self.get_logger().info('subscribers ready: clock started')
            self._publish_instant(self.runtime.instant())
            if self.lockstep:
                self._advance_lockstep()
        if self.lockstep:
            self._check_lockstep_timeout()
            return
        target = int((now - self.wall_start) * self.factor / self.plant.dt + 1e-6)
        # Catch up after a stall, but never more than 1 s of simulated time per tick.
        target = min(target, self.plant.step_index + int(1.0 / self.plant.dt))
        if target - self.plant.step_index > 2:
            self.overruns += 1          # the plant fell behind its clock by > 2 steps
        while self.plant.step_index < target and not self.done:
            self._step_and_publish()

    def _step_and_publish(self):
        """One model step: the runtime's events at t (reported), the periodic status,
        integration, the instant at t + dt published."""
        self._report(self.runtime.begin_step())
        if self.plant.step_index % self.status_every == 0 and self.plant.step_index:
            self._publish_status()
        self._publish_instant(self.runtime.integrate())
        if not self.lockstep:    # lockstep: done once the last instant's commands are in
            self._duration_reached()

    def _publish_instant(self, instant: Instant):
        """/clock (sim: every step; lockstep: every sensor instant), the sensor samples
        released now (stamped when measured), then the ground truth when due: the loops
        wait on the samples, the ground truth only goes to the record (which orders by
        stamp), so it does not delay them."""
        base = self.stamp_base_ns
        if self.clock_pub is not None and (instant.sensor_instant or not self.lockstep):
            self.clock_pub.publish(messages.clock(base + instant.t_ns))
        for sample in instant.samples:
            self.pubs[sample.name].publish(
                messages.sensor(sample, base + sample.stamp_ns, self.base_frame))
        truth = instant.ground_truth
        if truth is not None:
            st = base + truth.stamp_ns
            self.pubs['odometry'].publish(messages.odometry(truth.state, st, self.world_frame,
                                                            self.base_frame))
            self.pubs['fins'].publish(messages.fin_angles(truth.state, st, self.base_frame))

    # ---------------------------------------------------------------- events
    def _report(self, events):
        """Log and diagnose the runtime's events: each command watchdog trip (ERROR) and
        lift (OK); the fault starts and ends (logged), then the active faults."""
        faults_changed = False
        for e in events:
            if e.kind == COMMAND_LOST:
                self.get_logger().error(e.text)
                self.diagnose(DiagnosticStatus.ERROR, 'command watchdog', e.text,
                              self._lost_counts())
            elif e.kind == COMMAND_RESTORED:
                self.get_logger().info(e.text)
                self.diagnose(DiagnosticStatus.OK, 'command watchdog', e.text,
                              self._lost_counts())
            elif e.kind in (FAULT_STARTED, FAULT_ENDED):
                self.get_logger().warning(e.text)
                faults_changed = True
        if faults_changed:
            active = self.runtime.active_faults
            self.diagnose(DiagnosticStatus.WARN if active else DiagnosticStatus.OK, 'faults',
                          '; '.join(describe(f) for f in active) or 'no fault active',
                          {'active_faults': len(active)})

    def _lost_counts(self) -> dict:
        return {f'lost_{c}': n for c, n in self.plant.commands_lost_count.items()}

    def _publish_status(self):
        """The periodic 'plant: status' diagnostic (each 1 s of plant time): ERROR while a
        channel runs on its safe value for lack of commands, WARN when commands were
        clipped or rejected, lockstep timed out or the plant overran since the last
        status, else OK."""
        p = self.plant
        parts, level = [], DiagnosticStatus.OK
        if p.commands_lost:
            level = DiagnosticStatus.ERROR
            parts.append(f'no commands, safe values on {sorted(p.commands_lost)}')
        counts = {'clipped': sum(p.clipped_count.values()),
                  'rejected': sum(p.rejected_count.values()),
                  'refused_stamps': self.refused_stamps,
                  'untrusted_commands': sum(self.source_policy.rejected.values()),
                  'dropped_commands': sum(self.source_policy.dropped.values()),
                  'overruns': self.overruns}
        if self.barrier is not None:
            counts['lockstep_timeouts'] = sum(self.barrier.timeouts.values())
        # WARN for what happened since the last status (totals are in the values).
        new = {k: v - self.status_counts.get(k, 0) for k, v in counts.items()}
        self.status_counts = counts
        if any(new.values()):
            level = max(level, DiagnosticStatus.WARN)
            parts.append(', '.join(f'{k} {v}' for k, v in new.items() if v)
                         + ' in the last second')
        self.diagnose(level, 'status', '; '.join(parts) or 'OK',
                      {**counts, 'sim_time_s': round(p.time_ns * 1e-9, 3),
                       'largest_command_lag_s': round(self.max_lag, 3)})

    def diagnose(self, level: bytes, what: str, message: str, values: dict):
        """Publish one diagnostic_msgs/DiagnosticStatus named 'plant: <what>'."""
        self.diag_pub.publish(messages.diagnostics(
            self.stamp_base_ns + self.plant.time_ns, level, f'{self.get_name()}: {what}',
            message, values))

    # ---------------------------------------------------------------- faults
    def _on_inject_fault(self, request, response):
        """One fault entry (YAML text, at most bounded_yaml.REQUEST_LIMITS: 4096 bytes,
        8 levels, 64 nodes, 8 aliases), so a hostile request costs milliseconds at
        most: every refusal is success=false with one line saying why."""
        try:
            entry = bounded_yaml.parse_request(request.fault, '~/inject_fault')
            if isinstance(entry, dict) and 'at_s' not in entry:
                entry = {**entry, 'at_s': self.plant.time_ns * 1e-9}
            fault = parse_fault(entry, '~/inject_fault')
            if fault.kind == 'controller_kill':
                raise FaultError('controller_kill is carried out by the owner of the '
                                 'processes: call /auv/run_mission/inject_fault (run_mission.py)'
                                 ' or stop the process yourself')
            self.runtime.add_fault(fault)
        except ValueError as exc:           # DocumentError, FaultError
            response.success, response.message = False, ' '.join(str(exc).split())
            self.get_logger().warning(f'inject_fault refused: {response.message}',
                                      throttle_duration_sec=1.0)
            return response
        response.success, response.message = True, describe(fault)
        self.get_logger().info(f'fault injected: {response.message}')
        return response

    def _on_clear_faults(self, request, response):
        n = self.runtime.clear_faults()
        response.success, response.message = True, f'{n} active faults cleared'
        self.get_logger().info(response.message)
        return response

    # ---------------------------------------------------------------- end
    def summary_values(self) -> dict:
        """The run summary as data (the summary file's ``run``): simulated and wall time,
        clipped/rejected commands, lockstep timeouts and stale commands, recorder waits,
        commands lost, the largest command lag."""
        sim = self.plant.time_ns * 1e-9
        wall = time.monotonic() - self.wall_start if self.wall_start is not None else 0.0
        return {
            'sim_time_s': sim, 'wall_time_s': wall,
            'real_time_factor': sim / wall if wall > 0 else None,
            'clipped_commands': self.plant.clipped_count,
            'rejected_commands': self.plant.rejected_count,
            'lockstep_timeouts': dict(self.barrier.timeouts) if self.barrier else None,
            'stale_commands': dict(self.barrier.stale) if self.barrier else None,
            'recorder_waits': self.recorder_waits,
            'commands_lost': dict(self.plant.commands_lost_count),
            'largest_command_lag_s': self.max_lag,
            'overruns': self.overruns,
        }

    def summary(self) -> str:
        """The run summary as one line (the log's)."""
        v = self.summary_values()
        text = (f"{v['sim_time_s']:g} s simulated in {v['wall_time_s']:.2f} s wall"
                + (f" ({v['real_time_factor']:.1f}x)" if v['real_time_factor'] else '')
                + f"; clipped commands {v['clipped_commands']}, "
                f"rejected {v['rejected_commands']}")
        if self.barrier is not None:
            text += (f"; lockstep timeouts {v['lockstep_timeouts']}, "
                     f"stale commands {v['stale_commands']}")
        if v['recorder_waits']:
            text += f"; waited for the recorder {v['recorder_waits']} times"
        if any(v['commands_lost'].values()):
            text += f"; commands lost (safe values applied) {v['commands_lost']}"
        else:
            text += f"; largest command lag {v['largest_command_lag_s']:.3f} s"
        return text

    def write_summary(self, ended: str):
        """The summary file (if ``summary_file``): written whole (a temporary file renamed
        over it), so a reader never sees half of it. Times ``*_unix_s`` are wall clock
        (time.time) of: the node up, the clock started, the first command of each channel
        arrived (``first_command_unix_s``), the run ended."""
        path = self.config.summary_file
        if not path:
            return
        import json
        import os
        doc = {'schema': 'utm_auv.plant_summary', 'version': 1, 'ended': ended,
               'time_mode': self.config.time_mode,
               'node_up_unix_s': self.node_up_unix_s,
               'clock_started_unix_s': self.clock_started_unix_s,
               'first_command_unix_s': self.first_command_unix_s,
               'ended_unix_s': time.time(), 'run': self.summary_values()}
        tmp = f'{path}.{os.getpid()}.tmp'
        with open(tmp, 'w') as f:
            json.dump(doc, f, indent=2)
            f.write('\n')
        os.replace(tmp, path)

    def finish(self, signal_name: str | None):
        """Stopped before the end of the run (a signal): say where."""
        if not self.done:
            print(f'plant: stopped: {self.summary()}', flush=True)
            self.write_summary(f'signal {signal_name}' if signal_name else 'stopped')


def main(args=None):
    return run_node(PlantNode, args, name='plant', error_types=(VehicleFileError,))


if __name__ == '__main__':
    sys.exit(main())
