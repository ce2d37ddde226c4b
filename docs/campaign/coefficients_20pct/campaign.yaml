name: coefficients_20pct
description: Paper mission, hydrodynamic coefficients +-20 % by group
mission: paper
runs: 100
seed: 2026
parameters:
  hydrodynamics:
    groups:
      added_mass:
        uniform:
          low: 0.8
          high: 1.2
      damping:
        uniform:
          low: 0.8
          high: 1.2
      control:
        uniform:
          low: 0.8
          high: 1.2
