# Default parameters of the guidance node, written by scripts/param_files.py from its
# declarations (guidance_node.PARAMETERS: its own and guidance_runtime.PARAMETERS);
# tests/test_config_files.py keeps them in step. Each key ends with its unit; each comment:
# description, unit, range. All are read at start.
#   python3 scripts/guidance.py --ros-args --params-file <this file> -p mission_file:=survey.yaml
/**/guidance:
  ros__parameters:
    mission_file: ""                              # the mission YAML whose waypoint legs are flown
    trusted_sources: ["sensors/*=plant", "mission/*=mission", "navigation/fix=position_fix"]  # the only publishers whose messages are used, 'topic=node[|node]'
    law: "alos"                                   # guidance law: 'los' (plain line of sight), 'ilos' (integral) or 'alos' (adaptive: estimates the crab angle)
    lookahead_m: 20.0                             # look-ahead distance Delta along the segment m [1, 500]
    ilos_gain_m_s: 0.6                            # ILOS integral gain sigma: the offset sigma y grows at sigma times Delta e / (Delta^2 + (e + sigma y)^2) m/s [0, 10]
    alos_gain_rad_per_m_per_s: 0.0015             # ALOS adaptation gain gamma of the crab-angle estimate rad/(m s) [0, 1]
    max_crab_rad: 0.5235987755982988              # bound of the ILOS offset angle and the ALOS crab-angle estimate rad [0.01, 1.2]
    switching: "perpendicular"                    # next waypoint when 'circle': within the leg's acceptance radius, or 'perpendicular': within it or past the line through the waypoint perpendicular to the segment
    magnetic_declination_rad: 0.0                 # true heading = compass heading + this (east positive) rad [-3.14159, 3.14159]
    dvl_hold_s: 2.0                               # dead reckoning goes on with the last DVL velocity this long without a measurement, then stops s [0, 60]
    water_density_kg_m3: 1025.0                   # for depth from pressure kg/m^3 [990, 1050]
    atmospheric_pressure_pa: 101325.0             # for depth from pressure Pa [80000, 110000]
    gravity_m_s2: 9.81                            # for depth from pressure m/s^2 [9.7, 9.9]
