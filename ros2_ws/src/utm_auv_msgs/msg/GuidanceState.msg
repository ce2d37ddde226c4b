# The guidance node's state (utm_auv_guidance), one per update (per mission setpoint).
# Positions are local north/east in metres (NED plane) from the mission's origin (0, 0:
# where the dead reckoning starts); headings rad, clockwise from north (marine
# convention); depth m, positive DOWN. Navigation is the vehicle's own: the position is
# dead-reckoned from compass, DVL velocity over ground and pressure depth (and external
# fixes when given), never the simulator's ground truth.

std_msgs/Header header            # stamp: the mission setpoint's (the pressure sample's)

bool active                       # a waypoint leg is being flown (else the mission's
                                  # setpoints pass through and the errors are NaN)
uint32 leg_index                  # the mission's leg, 0-based
uint32 segment_index              # active segment, 0-based: 0 runs from where the leg
                                  # began to waypoint 1
uint32 segment_count
bool route_complete               # the leg's last waypoint reached
string law                        # los, ilos or alos

float64 cross_track_error         # m, + to starboard of the segment (right of it)
float64 along_track_error         # m along the segment from its start
float64 segment_length            # m
float64 integral_state            # ILOS sigma*y (m) or ALOS crab-angle estimate (rad); 0 for LOS

float64 heading_setpoint          # rad, compass heading sent to the heading loop
float64 depth_setpoint            # m, sent to the depth loop

float64 previous_waypoint_north   # m: start of the active segment
float64 previous_waypoint_east
float64 waypoint_north            # m: the waypoint steered to
float64 waypoint_east

float64 position_north            # m, dead-reckoned
float64 position_east
float64 position_depth            # m, from pressure
float64 distance_travelled        # m over ground since the start
float64 unaided_time              # s without a DVL velocity (position held)
uint32 fixes                      # external position fixes taken
