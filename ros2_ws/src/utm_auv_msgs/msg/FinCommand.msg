# Commanded deflection of one control surface; the topic names the surface
# (cmd/rudder, cmd/stern_plane, cmd/bow_planes).
# Sign convention of the NPS AUV II model (Healey & Lienard 1993):
#   rudder      > 0: trailing edge to port -> vehicle turns to PORT (yaw rate < 0)
#   stern plane > 0: nose DOWN pitching moment -> vehicle dives
#   bow planes  > 0: same sense as the stern plane force (downward lift on the bow)
# The stamp is the time of the sensor sample(s) the command was computed from.

std_msgs/Header header

float64 angle                 # rad; the plant clips to its limit (+-20 deg = +-0.349 rad)
