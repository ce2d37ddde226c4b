"""QoS of every topic of the graph, in one place (the contract is in the README's topic
table); the plant, the controllers, the mission node and the tools import it from here.

- Sensors, ground truth, controller state, /diagnostics: RELIABLE, VOLATILE,
  KEEP_LAST 100 (10 s of the fastest sensor in real time). A reliable publisher still
  serves best-effort subscribers such as `ros2 topic echo --qos-reliability best_effort`.
- Commands (cmd/*), as published by the controllers: RELIABLE, TRANSIENT_LOCAL,
  KEEP_LAST 100. Transient-local so that a command written before its reader is matched
  both ways is not lost: discovery completes on each side separately, and on a loaded
  machine the plant may send the first lockstep sample before a controller's command
  writer knows the plant's reader; the reader then gets the command from the writer's
  history. The lockstep plant subscribes TRANSIENT_LOCAL (``COMMAND_QOS``, it needs
  every command); in the other modes it subscribes VOLATILE (``COMMAND_QOS_VOLATILE``:
  a restarted plant takes no old commands, and a plain ``ros2 topic pub`` reaches it).
  With ``best_effort_commands`` it subscribes BEST_EFFORT (controllers on another host
  across a lossy link: a lost command is replaced by the next one instead of being
  waited for; never with lockstep).
- Setpoints, mission status, safety stage: RELIABLE, TRANSIENT_LOCAL ("latched"),
  KEEP_LAST 10, so that a controller that (re)starts receives the setpoint in force at
  once.
- Inputs over a lossy link (``best_effort_inputs``): BEST_EFFORT, VOLATILE; a RELIABLE
  subscription would wait for the repair of every lost sample (Fast DDS repairs after
  its heartbeat, about a second or more), a best-effort one takes the next sample.
- Operator setpoints (operator/<loop>, the mission node's input): RELIABLE,
  TRANSIENT_LOCAL, KEEP_LAST 10, and the operator publishes them so (``ros2 topic pub
  --qos-durability transient_local``): `ros2 topic pub --once` publishes as soon as one
  subscription matches (the bag recorder's may be first), and the mission node, matched
  moments later, still gets the message from the publisher's history.
- /clock: KEEP_LAST 1, RELIABLE (rclpy's time source subscribes best effort).
- The recorder's acknowledgements in lockstep (``recorder_ack_topic``): RELIABLE,
  VOLATILE, KEEP_LAST 100; every one counts.
"""
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy


def _profile(depth: int, reliable: bool = True, latched: bool = False) -> QoSProfile:
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=(ReliabilityPolicy.RELIABLE if reliable
                                   else ReliabilityPolicy.BEST_EFFORT),
                      durability=(DurabilityPolicy.TRANSIENT_LOCAL if latched
                                  else DurabilityPolicy.VOLATILE))


SENSOR_QOS = _profile(100)
STATE_QOS = SENSOR_QOS
DIAGNOSTICS_QOS = SENSOR_QOS
COMMAND_QOS = _profile(100, latched=True)
COMMAND_QOS_VOLATILE = _profile(100)
COMMAND_QOS_BEST_EFFORT = _profile(100, reliable=False)
INPUT_QOS_BEST_EFFORT = _profile(100, reliable=False)
SETPOINT_QOS = _profile(10, latched=True)
OPERATOR_QOS = _profile(10, latched=True)
CLOCK_QOS = _profile(1)
ACK_QOS = _profile(100)
