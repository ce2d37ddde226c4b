# Velocity over the ground from a Doppler velocity log (bottom track).
# The velocity is expressed in the frame named by header.frame_id, which follows
# REP-103 (x forward, y LEFT, z UP for a DVL mounted aligned with base_link).
# Without bottom lock the velocity is unknown: bottom_lock is false and the
# velocity components and altitude are NaN. Never use the velocity when
# bottom_lock is false.

std_msgs/Header header                 # stamp: time the ping was measured

geometry_msgs/Vector3 velocity         # m/s, over ground, in header.frame_id
float64[9] velocity_covariance         # (m/s)^2, row-major xyz; [0] = -1 if unknown
bool bottom_lock                       # true: velocity and altitude are valid
float64 altitude                       # m above the sea floor (along the vertical); NaN if unknown
