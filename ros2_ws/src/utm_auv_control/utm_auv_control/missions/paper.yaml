# Default mission of the design study: one step in each control loop, one after the
# other, so every controller's step response can be read off on its own.
#
# Initial condition (set by the simulator, not by this file): the vehicle runs at
# 10 m depth, heading 0 (north), 1.0 m/s. Mission time t = 0 is the start.
#
#   t =   0 s  speed step      1.0 -> 1.5 m/s   (heading 0 deg, depth 10 m held)
#   t =  50 s  heading change  0 -> 10 deg      (as in the paper)
#   t = 150 s  depth change    10 -> 30 m       (a 20 m step)
#   t = 350 s  mission completed; the last setpoints are held
#
# Units: speed m/s; heading deg (or rad), compass heading clockwise from north; depth m,
# positive down. 'hold' keeps the previous leg's setpoint.
# Format: see utm_auv_control/mission.py.

name: paper
description: "Speed, heading and depth steps of the design study (1.5 m/s, 10 deg, 20 m)"

legs:
  - name: speed_step
    speed: {m_s: 1.5}          # step from the initial 1.0 m/s
    heading: {deg: 0}          # keep north
    depth: {m: 10}             # keep the initial depth
    end: {duration_s: 50}      # t = 0 ... 50 s

  - name: heading_change
    speed: hold                # 1.5 m/s
    heading: {deg: 10}         # 10 deg step to starboard, starts at t = 50 s
    depth: hold                # 10 m
    end: {duration_s: 100}     # t = 50 ... 150 s

  - name: depth_change
    speed: hold                # 1.5 m/s
    heading: hold              # 10 deg
    depth: {m: 30}             # 20 m step down, starts at t = 150 s
    end: {duration_s: 200}     # t = 150 ... 350 s
