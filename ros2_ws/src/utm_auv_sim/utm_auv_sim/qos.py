"""QoS of the plant's topics (the contract is in the README's topic table).

Sensors, ground truth and commands: RELIABLE, VOLATILE, KEEP_LAST 100 (10 s of the fastest sensor in real time) -- reliable so
that the lockstep mode can count on every command, and a reliable publisher still
serves best-effort subscribers such as `ros2 topic echo --qos-reliability best_effort`.
/clock: KEEP_LAST 1, RELIABLE (rclpy's time source subscribes best effort).
With ``best_effort_commands`` the plant subscribes the commands BEST_EFFORT (controllers
on another host across a lossy link: a lost command is replaced by the next one instead
of being waited for; never with lockstep, which needs every command).
"""
from rclpy.qos import QoSProfile, ReliabilityPolicy, DurabilityPolicy, HistoryPolicy

SENSOR_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)
COMMAND_QOS = SENSOR_QOS
COMMAND_QOS_BEST_EFFORT = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                                     reliability=ReliabilityPolicy.BEST_EFFORT,
                                     durability=DurabilityPolicy.VOLATILE)
CLOCK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                       reliability=ReliabilityPolicy.RELIABLE)
# The bag recorder's acknowledgements in lockstep (recorder_ack_topic): every one counts.
ACK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.VOLATILE)
