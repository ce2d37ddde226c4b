# Actual (lagged, saturated) deflection of every control surface, from the plant.
# Sign conventions as in FinCommand.msg.

std_msgs/Header header

float64 rudder                # rad
float64 stern_plane           # rad
float64 bow_plane_port        # rad
float64 bow_plane_starboard   # rad
