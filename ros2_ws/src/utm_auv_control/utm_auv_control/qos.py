"""QoS of the control side's topics (the contract is in the README's topic table).

Sensors in, commands and controller state out: RELIABLE, VOLATILE, KEEP_LAST 100.
Setpoints and mission status: RELIABLE, TRANSIENT_LOCAL ("latched"), KEEP_LAST 10, so
that a controller that (re)starts receives the setpoint in force at once.
Over a lossy link (a controller on another host than the plant) a RELIABLE subscription
waits for the repair of every lost sample (Fast DDS repairs after its heartbeat, about
a second or more): with ``best_effort_inputs`` the controllers subscribe their sensors
BEST_EFFORT instead (INPUT_QOS_BEST_EFFORT), and their setpoints BEST_EFFORT and VOLATILE
(the mission sends one per sample): a lost sample is simply missing, the next one comes
on time (the README's two-host section has the measurements).
"""
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

SENSOR_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)
COMMAND_QOS = STATE_QOS = SENSOR_QOS
INPUT_QOS_BEST_EFFORT = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                                   reliability=ReliabilityPolicy.BEST_EFFORT,
                                   durability=DurabilityPolicy.VOLATILE)
SETPOINT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)
# /diagnostics: as in the ROS diagnostics stack (reliable, volatile).
DIAGNOSTICS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                             reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.VOLATILE)
