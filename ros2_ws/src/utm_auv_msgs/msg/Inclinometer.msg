# Pitch and roll of the vehicle from a two-axis inclinometer (the gravity vector
# seen in the body frame).
# Marine convention: zyx Euler angles of the body frame (x forward, y starboard,
# z down) relative to NED.
#   pitch > 0: nose UP      (note: the opposite sign of a REP-103 FLU pitch)
#   roll  > 0: starboard side DOWN (same sign as a REP-103 FLU roll)

std_msgs/Header header        # stamp: time the sample was measured; frame_id: sensor frame

float64 pitch                 # rad, positive nose up, in [-pi/2, pi/2]
float64 roll                  # rad, positive starboard down, in (-pi, pi]
float64 pitch_variance        # rad^2; -1 if unknown
float64 roll_variance         # rad^2; -1 if unknown
