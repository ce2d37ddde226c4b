"""QoS of the control side's topics (the contract is in the README's topic table).

Sensors in, commands and controller state out: RELIABLE, VOLATILE, KEEP_LAST 100.
Setpoints and mission status: RELIABLE, TRANSIENT_LOCAL ("latched"), KEEP_LAST 10, so
that a controller that (re)starts receives the setpoint in force at once.
"""
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

SENSOR_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)
COMMAND_QOS = STATE_QOS = SENSOR_QOS
SETPOINT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)
# /diagnostics: as in the ROS diagnostics stack (reliable, volatile).
DIAGNOSTICS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                             reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.VOLATILE)
