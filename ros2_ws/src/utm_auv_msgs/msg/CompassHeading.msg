# Heading from a (fluxgate) compass.
# Marine convention: heading is measured clockwise from north, looking down,
# i.e. the yaw angle psi of the body (x forward, y starboard, z down) relative to NED.
# heading = 0 points north, pi/2 points east. Range [0, 2*pi).
# Converting to a REP-103 ENU yaw: yaw_enu = pi/2 - heading.

std_msgs/Header header        # stamp: time the sample was measured; frame_id: sensor frame

float64 heading               # rad, clockwise from north, in [0, 2*pi)
float64 heading_variance      # rad^2; -1 if unknown
bool magnetic                 # true: relative to magnetic north; false: true north
