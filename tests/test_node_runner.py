"""The shared node runner (utm_auv_common.node_runtime.run_node) with a node that falls
behind its clock: its subscriptions are still served after every tick.

rclpy's executor serves one callback per spin_once, a ready timer before any
subscription, so a node whose tick takes longer than one of its timer periods would,
with only one spin_once per tick, take at most one message per two ticks and fall
ever further behind its queue (14 of 40 here with it).
That starved the plant's command subscriptions in a free-running graph that fell
behind (test_safety_graph). The SourceAwareExecutor's spin_once runs every callback
ready after its wait. The node here is such a node, in its own process (run_node
owns the process's signals) on its own ROS_DOMAIN_ID, localhost discovery."""
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

from ros_helpers import fresh_domain_id

ROOT = Path(__file__).resolve().parents[1]

NODE = textwrap.dedent('''
    import json, sys, time
    sys.path.insert(0, {scripts!r})
    import _auv_env
    _auv_env.ensure()
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import UInt32
    from utm_auv_common.node_runtime import run_node

    TICKS = 40

    class Behind(Node):
        """Every tick takes 30 ms (a plant catching up) and sends one message to
        itself through DDS; a 5 ms timer is ready again by the end of each tick."""

        def __init__(self):
            super().__init__('behind')
            qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
            self.pub = self.create_publisher(UInt32, '/behind/x', qos)
            self.got, self.timer_runs, self.ticks = [], 0, 0
            self.create_subscription(UInt32, '/behind/x', lambda m: self.got.append(m.data),
                                     qos)
            self.create_timer(0.005, self.on_timer)
            self.done = False

        def on_timer(self):
            self.timer_runs += 1

        def next_tick_time(self, now):
            return now                  # always due again: the node is behind

        def tick(self):
            if self.ticks == 0:         # the subscription matched first
                while self.pub.get_subscription_count() < 1:
                    time.sleep(0.01)
            if self.ticks >= TICKS:
                self.done = True
                return
            time.sleep(0.03)
            self.pub.publish(UInt32(data=self.ticks))
            self.ticks += 1

        def finish(self, _signal):
            print(json.dumps({{'got': self.got, 'timer_runs': self.timer_runs}}),
                  flush=True)

    sys.exit(run_node(Behind, name='behind'))
''')


def run(tmp_path) -> dict:
    script = tmp_path / 'behind.py'
    script.write_text(NODE.format(scripts=str(ROOT / 'scripts')))
    env = dict(os.environ, ROS_DOMAIN_ID=str(fresh_domain_id()),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    r = subprocess.run([sys.executable, str(script)], env=env, capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_a_node_behind_its_clock_still_takes_its_messages(tmp_path):
    got = run(tmp_path)
    # 40 messages sent, one per 30 ms tick: all but the last few (in flight when the
    # node stops) taken, in order, while the timer still runs (one callback per
    # spin_once, rclpy's way, took 14 and left the rest queued).
    assert got['got'] == list(range(len(got['got']))) and len(got['got']) >= 35, got
    assert got['timer_runs'] >= 35, got
