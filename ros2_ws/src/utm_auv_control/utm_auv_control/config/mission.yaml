# Default parameters of the mission node, written by scripts/param_files.py from its
# declarations (mission_node.PARAMETERS: its own and mission_runtime.PARAMETERS, the
# envelope's from supervisor.Envelope); tests/test_config_files.py keeps them in step. Each
# key ends with its unit; each comment: description, unit, range. Those not read-only may
# change while the mission flies (checked on set), all others are read at start.
#   python3 scripts/mission.py --ros-args --params-file <this file>
#   ros2 param set /auv/mission abort_pitch_rad 0.2
/**/mission:
  ros__parameters:
    mission_file: ""                              # mission YAML; empty = the design study mission (missions/paper.yaml)
    topic_namespace: ""                           # prefix for all topics; empty = the node namespace
    run_id: ""                                    # the run this mission belongs to, in every MissionStatus (run_mission.py sets it); '' = a random one
    trusted_sources: ["sensors/*=plant", "cmd/propeller=speed_controller"]  # the only publishers whose messages the supervisor uses, 'topic=node[|node]' (as the controllers' trusted_sources)
    operator_sources: ["/operator"]               # the nodes whose operator/<loop> setpoints are taken (names relative to the node's namespace unless they start with '/'; e.g. ros2 topic pub -n operator); empty = no operator control (the topics are not subscribed)
    start_time_s: 0.0                             # mission start on the node clock (sim time from 0 in sim mode); the mission starts at the first pressure sample at or after it s [0, 1e6]
    autostart: true                               # start at start_time_s; false: wait for the mission/start service (std_srvs/Trigger), e.g. from the station
    water_density_kg_m3: 1025.0                   # for depth from pressure kg/m^3 [990, 1050]
    atmospheric_pressure_pa: 101325.0             # for depth from pressure Pa [80000, 110000]
    gravity_m_s2: 9.81                            # for depth from pressure m/s^2 [9.7, 9.9]
    sync_slop_s: 0.025                            # largest stamp difference between paired sensor samples s [0, 1] (run time)
    supervisor: true                              # check the envelope and abort on a violation
    max_depth_m: 100.0                            # abort deeper than this; a mission leg deeper is refused m [1, 1000]
    min_depth_m: 1.0                              # a mission leg shallower than this is refused, except 'depth: surface' (the hull, 0.53 m across, stays under; the abort still surfaces) m [0, 1000]
    min_altitude_m: 2.0                           # over the sea floor (DVL with bottom lock), abort below m [0.1, 1000]
    max_pitch_rad: 0.5235987755982988             # abort beyond |pitch| rad [0.01, 1.5708]
    max_roll_rad: 0.5235987755982988              # abort beyond |roll| rad [0.01, 3.14159]
    max_mission_time_s: 3600.0                    # abort when the mission runs longer s [1, 1e6]
    max_sensor_age_s: 2.0                         # abort when a supervised sensor gave no valid sample for longer s [0.01, 60]
    frozen_timeout_s: 2.0                         # a supervised sensor repeating exactly the same value this long is frozen (0 = no check) s [0, 60]
    min_speed_m_s: 0.3                            # abort when the DVL speed stays below this (0 = off) ... m/s [0, 3]
    min_speed_time_s: 5.0                         # ... for longer than this s [0.1, 3600]
    propeller_tolerance: 0.3                      # abort when the shaft speed differs from its command by more than this fraction + 5 rad/s (0 = off) ... [0, 10]
    propeller_time_s: 3.0                         # ... for longer than this s [0.1, 3600]
    escalation_time_s: 10.0                       # during an abort: attitude beyond max_pitch_rad/max_roll_rad this long after a stage began, or sinking this long, escalates s [0.1, 3600] (run time)
    sink_margin_m: 1.0                            # during an abort: deeper than the shallowest depth of the stage by more than this is sinking m [0.1, 100] (run time)
    supervised_sensors: ["pressure", "compass", "gyro", "inclinometer", "dvl"]  # sensors whose age (max_sensor_age_s) is supervised
    abort_action: "surface"                       # 'surface' (climb at abort_pitch_rad) or 'surface_now' (depth setpoint 0 at once) (run time)
    abort_speed_m_s: 1.0                          # speed setpoint after an abort m/s [0, 3] (run time)
    abort_pitch_rad: 0.17453292519943295          # climb pitch of the surface ramp after an abort rad [0.01, 0.785398] (run time)
    surfaced_depth_m: 0.5                         # during an abort: a measured depth this shallow is surfaced (the status says so, and the speed setpoint becomes surface_speed_m_s) m [0.01, 10] (run time)
    surface_speed_m_s: 0.0                        # speed setpoint once an abort has surfaced: 0 stops the propeller (the vehicle floats), more loiters on the abort heading m/s [0, 3] (run time)
    operator_timeout_s: 0.0                       # operator control: with no operator setpoint for this long (node clock) every loop goes back to the mission (0 = never) s [0, 3600] (run time)
    check_period_s: 0.1                           # node clock between sensor-age checks (at most max_sensor_age_s / 2) s [0.001, 10] (run time)
    lockstep: false                               # lockstep sim time: the periodic diagnostics follow the sample stamps and carry no arrival-time values, so that a run is reproducible to the byte
