# The design study's mission (utm_auv_control/missions/paper.yaml: a speed step, a
# 10 deg heading change at 50 s, a 20 m depth change at 150 s) flown with the
# hydrodynamic coefficients of the NPS AUV II vehicle file wrong by up to +-20 %: the
# added-mass derivatives (*dot), the damping derivatives (the rest but the fin ones)
# and the fin derivatives (dr, ds, db) each scaled by its own factor, uniform in
# [0.8, 1.2], per run; the default sensor errors with each run's own seed; the loops'
# default gains. Format: utm_auv_campaign/campaign_file.py.
#
#   python3 scripts/campaign.py ros2_ws/src/utm_auv_campaign/utm_auv_campaign/campaigns/coefficients_20pct.yaml
name: coefficients_20pct
description: "Paper mission, hydrodynamic coefficients +-20 % by group"
mission: paper
runs: 100
seed: 2026
parameters:
  hydrodynamics:
    groups:
      added_mass: {uniform: {low: 0.8, high: 1.2}}
      damping: {uniform: {low: 0.8, high: 1.2}}
      control: {uniform: {low: 0.8, high: 1.2}}
