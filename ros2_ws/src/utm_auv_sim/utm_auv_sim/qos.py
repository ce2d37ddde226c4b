"""QoS of the plant's topics (the contract is in the README's topic table).

Sensors, ground truth and commands: RELIABLE, VOLATILE, KEEP_LAST 100 (10 s of the fastest sensor in real time) -- reliable so
that the lockstep mode can count on every command, and a reliable publisher still
serves best-effort subscribers such as `ros2 topic echo --qos-reliability best_effort`.
/clock: KEEP_LAST 1, RELIABLE (rclpy's time source subscribes best effort).
"""
from rclpy.qos import QoSProfile, ReliabilityPolicy, DurabilityPolicy, HistoryPolicy

SENSOR_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)
COMMAND_QOS = SENSOR_QOS
CLOCK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                       reliability=ReliabilityPolicy.RELIABLE)
