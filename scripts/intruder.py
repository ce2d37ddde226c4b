#!/usr/bin/env python3
"""A hostile peer on the domain, for tests and benchmarks: floods a fin-command topic.

    python3 scripts/intruder.py [--topic /auv/cmd/rudder] [--angle-deg 20] [--period 0.0005]

Node ``/intruder`` publishes FinCommand(angle) on ``--topic`` about every ``--period`` s
(RELIABLE, the commands' QoS as a plain peer would guess it), each stamped with the
newest stamp of the plant's ``/auv/ground_truth/fins`` so that only the source check can
refuse it. It prints ``sent N`` every 500 messages and runs until SIGINT/SIGTERM.
"""
import argparse
import math
import signal
import sys
import time


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--topic', default='/auv/cmd/rudder')
    ap.add_argument('--angle-deg', type=float, default=20.0)
    ap.add_argument('--period', type=float, default=0.0005, help='s between messages')
    args = ap.parse_args(argv)
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from utm_auv_msgs.msg import FinAngles, FinCommand
    rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    signal.signal(signal.SIGINT, lambda *_: stop.append(1))
    node = rclpy.create_node('intruder')
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    newest = {}
    node.create_subscription(FinAngles, '/auv/ground_truth/fins',
                             lambda m: newest.__setitem__('stamp', m.header.stamp), qos)
    pub = node.create_publisher(FinCommand, args.topic, qos)
    msg = FinCommand(angle=math.radians(args.angle_deg))
    sent = 0
    while not stop:
        rclpy.spin_once(node, timeout_sec=0.0)
        if 'stamp' in newest:
            msg.header.stamp = newest['stamp']
            pub.publish(msg)
            sent += 1
            if sent % 500 == 0:
                print('sent', sent, flush=True)
        time.sleep(args.period)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
