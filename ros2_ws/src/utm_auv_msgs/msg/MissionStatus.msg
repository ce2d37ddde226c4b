# Progress of the mission node.

uint8 STATE_WAITING = 0       # loaded, waiting for sensors / start
uint8 STATE_RUNNING = 1       # flying leg leg_index
uint8 STATE_COMPLETED = 2     # every leg finished
uint8 STATE_ABORTED = 3       # stopped by the supervisor or by request; reason in message
uint8 STATE_FAILED = 4        # a leg timed out before its end condition was met

std_msgs/Header header

uint8 state
string state_name             # "waiting", "running", "completed", "aborted", "failed"
uint32 leg_index              # 0-based
uint32 leg_count
string leg_name
float64 time_in_leg           # s
float64 mission_time          # s since the mission started
string message                # human-readable detail (e.g. the abort reason)
bool surfaced                 # an abort has brought the vehicle to the surface (measured depth within the mission node's surfaced_depth); its speed is then surface_speed (0: propeller stopped)
string[] operator_loops       # the loops ('speed', 'heading', 'depth') whose setpoint is the operator's (operator/<loop>); not empty: the leg is paused
string run_id                 # the run this mission belongs to (run_mission.py sets it; a status of another run is not ours)
