"""The small campaign the campaign tests fly: a 40 s mission (speed step, a 15 deg
heading change at 10 s, a 3 m depth change at 20 s), 8 runs over every kind of field
(coefficients, trim, sensor noise, current, start depth, a controller law), and its
rows flown serially once per test process (the reference the engines must match)."""
from __future__ import annotations

import copy
import functools

SMALL = {
    'name': 'small',
    'mission': {'name': 'short', 'legs': [
        {'name': 'settle', 'speed': {'m_s': 1.5}, 'heading': {'deg': 0}, 'depth': {'m': 10},
         'end': {'duration_s': 10}},
        {'name': 'turn', 'speed': 'hold', 'heading': {'deg': 15}, 'depth': 'hold',
         'end': {'duration_s': 10}},
        {'name': 'dive', 'speed': 'hold', 'heading': 'hold', 'depth': {'m': 13},
         'end': {'duration_s': 20}}]},
    'runs': 8,
    'seed': 11,
    'parameters': {
        'hydrodynamics': {'groups': {'added_mass': {'uniform': {'low': 0.8, 'high': 1.2}},
                                     'damping': {'uniform': {'low': 0.8, 'high': 1.2}}},
                          'coefficients': {'Mqdot': {'normal': {'mean': 1.0, 'std': 0.1,
                                                                'low': 0.7, 'high': 1.3}}}},
        'trim': {'buoyancy_scale': {'uniform': {'low': 0.995, 'high': 1.005}}},
        'sensors': {'noise_scale': {'uniform': {'low': 0.5, 'high': 2.0}}},
        'ocean_current': {'speed': {'uniform': {'low': {'m_s': 0}, 'high': {'m_s': 0.3}}},
                          'direction': {'uniform': {'low': {'deg': 0}, 'high': {'deg': 360}}}},
        'initial': {'depth': {'normal': {'mean': {'m': 10}, 'std': {'m': 0.3},
                                         'low': {'m': 9}, 'high': {'m': 11}}}},
        'controllers': {'heading': {'law': {'choice': ['pid', 'sliding_mode']}}},
    },
}


def small_doc(**changes) -> dict:
    doc = copy.deepcopy(SMALL)
    doc.update(changes)
    return doc


def small_campaign(**changes):
    from utm_auv_campaign.campaign_file import parse_campaign
    return parse_campaign(small_doc(**changes), 'small.yaml')


@functools.lru_cache(maxsize=None)
def serial_rows() -> tuple:
    """The 8 rows of SMALL flown in this process, by index."""
    from utm_auv_campaign.campaign_run import fly
    c = small_campaign()
    return tuple(fly(c, i) for i in range(c.runs))
