# Velocity over the ground from a Doppler velocity log (bottom track).
# The velocity is expressed in the frame named by header.frame_id, which follows
# REP-103 (x forward, y LEFT, z UP for a DVL mounted aligned with base_link).
# Without a valid measurement the velocity is unknown: bottom_lock is false and the
# velocity components and altitude are NaN. Never use the velocity when
# bottom_lock is false. status says why: no bottom return (the sea floor out of the
# DVL's range: lock lost until the altitude is back in range) or a dropout (this one
# ping gave no valid measurement, the sea floor in range).

uint8 STATUS_OK = 0                    # bottom lock: velocity and altitude valid
uint8 STATUS_NO_BOTTOM_LOCK = 1        # no bottom return: the sea floor out of range
uint8 STATUS_DROPOUT = 2               # no valid measurement from this ping

std_msgs/Header header                 # stamp: time the ping was measured

geometry_msgs/Vector3 velocity         # m/s, over ground, in header.frame_id
float64[9] velocity_covariance         # (m/s)^2, row-major xyz; [0] = -1 if unknown
bool bottom_lock                       # true: velocity and altitude are valid
uint8 status                           # STATUS_*: OK with bottom_lock, else why not
float64 altitude                       # m above the sea floor (along the vertical); NaN if unknown
