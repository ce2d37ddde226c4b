# A short campaign over the sea, the trim, the sensors and the start (the tests' and the
# benchmark's example): a 90 s mission with a heading change at 30 s and a 5 m depth
# change at 45 s, flown with an ocean current of up to 0.3 m/s towards any direction
# (clockwise from north), buoyancy and weight +-0.5 %, the sensor noise x0.5 ... x2,
# the start depth around 10 m, and either heading law. Format:
# utm_auv_campaign/campaign_file.py.
name: sea_and_trim
description: "Short mission: current, trim, sensor noise, start depth, heading law"
mission:
  name: short
  legs:
    - {name: settle, speed: {m_s: 1.5}, heading: {deg: 0}, depth: {m: 10}, end: {duration_s: 30}}
    - {name: turn, speed: hold, heading: {deg: 20}, depth: hold, end: {duration_s: 15}}
    - {name: dive, speed: hold, heading: hold, depth: {m: 15}, end: {duration_s: 45}}
runs: 8
seed: 7
parameters:
  hydrodynamics:
    groups:
      all: {normal: {mean: 1.0, std: 0.1, low: 0.7, high: 1.3}}
  trim:
    buoyancy_scale: {uniform: {low: 0.995, high: 1.005}}
    mass_scale: {uniform: {low: 0.995, high: 1.005}}
  sensors:
    noise_scale: {uniform: {low: 0.5, high: 2.0}}
  ocean_current:
    speed: {uniform: {low: {m_s: 0}, high: {m_s: 0.3}}}
    direction: {uniform: {low: {deg: 0}, high: {deg: 360}}}
  initial:
    depth: {normal: {mean: {m: 10}, std: {m: 0.5}, low: {m: 8}, high: {m: 12}}}
  controllers:
    heading:
      law: {choice: [pid, sliding_mode]}
