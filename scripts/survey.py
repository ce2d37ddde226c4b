#!/usr/bin/env python3
"""Write a lawnmower survey mission file (utm_auv_guidance/survey_pattern.py).

    python3 scripts/survey.py --corner 0 0 --corner 0 300 --corner 200 300 --corner 200 0 \\
        --spacing 40 --depth 10 --speed 1.5 -o survey.yaml
    python3 scripts/survey.py --origin 1.4655 103.6386 --latlon \\
        --corner 1.4660 103.6390 --corner 1.4660 103.6420 --corner 1.4680 103.6420 \\
        --spacing 30 --altitude 8 --speed 1.5 -o survey.yaml

Corners go around a convex area, as local north east in metres from the origin (the
point where the vehicle's navigation starts), or with --latlon as latitude longitude in
degrees (then --origin LAT LON is required and is written into the file). The lines run
parallel to the first edge, --spacing metres apart; one waypoint leg per line
(line_1, line_2, ...), each with --acceptance-radius and a timeout of twice its path at
--speed plus 120 s. The file is checked by the mission parser before it is written;
exit code 2 (and nothing written) on bad arguments.
"""
import argparse
import sys

import _auv_env

_auv_env.ensure()

import yaml  # noqa: E402
from utm_auv_control.mission import MissionError, parse_mission  # noqa: E402
from utm_auv_guidance.survey_pattern import SurveyError, lawnmower, mission_document  # noqa: E402
from utm_auv_guidance.waypoints import Origin  # noqa: E402

DEG = 3.141592653589793 / 180.0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--corner', nargs=2, type=float, action='append', required=True,
                    metavar=('NORTH', 'EAST'), help='a corner of the area (m, or deg with --latlon)')
    ap.add_argument('--latlon', action='store_true', help='corners are latitude longitude, deg')
    ap.add_argument('--origin', nargs=2, type=float, metavar=('LAT', 'LON'),
                    help='latitude longitude (deg) of the local origin')
    ap.add_argument('--spacing', type=float, required=True, help='line spacing, m')
    level = ap.add_mutually_exclusive_group(required=True)
    level.add_argument('--depth', type=float, help='depth of the lines, m (positive down)')
    level.add_argument('--altitude', type=float, help='altitude above the sea floor, m (DVL)')
    ap.add_argument('--speed', type=float, required=True, help='speed through the water, m/s')
    ap.add_argument('--acceptance-radius', type=float, default=10.0, help='m (default 10)')
    ap.add_argument('--name', default='survey')
    ap.add_argument('-o', '--output', required=True, help='mission file to write')
    args = ap.parse_args(argv)
    try:
        if args.latlon and args.origin is None:
            raise SurveyError('--latlon needs --origin LAT LON')
        origin = Origin(args.origin[0] * DEG, args.origin[1] * DEG) if args.origin else None
        corners = [origin.to_local(a * DEG, b * DEG) for a, b in args.corner] if args.latlon \
            else [tuple(c) for c in args.corner]
        lines = lawnmower(corners, args.spacing)
        doc = mission_document(
            lines, speed=args.speed, depth=args.depth, altitude=args.altitude,
            acceptance_radius=args.acceptance_radius, name=args.name,
            description=f'lawnmower survey: {len(lines)} lines {args.spacing:g} m apart '
                        '(scripts/survey.py)')
        if origin is not None:
            doc['origin'] = {'lat': {'deg': args.origin[0]}, 'lon': {'deg': args.origin[1]}}
        parse_mission(doc, args.output)
    except (SurveyError, MissionError) as exc:
        print(f'survey.py: {exc}', file=sys.stderr)
        return 2
    with open(args.output, 'w') as f:
        yaml.safe_dump(doc, f, sort_keys=False, default_flow_style=None)
    length = sum(((a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2) ** 0.5 for a, b in lines)
    print(f'{args.output}: {len(lines)} lines, {length:.0f} m of lines')
    return 0


if __name__ == '__main__':
    sys.exit(main())
