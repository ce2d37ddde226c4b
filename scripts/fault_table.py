#!/usr/bin/env python3
"""Print (or write into README.md) the fault table: every fault scenario of
tests/fault_scenarios.py flown in the offline graph and measured.

    python3 scripts/fault_table.py            # print the table
    python3 scripts/fault_table.py --write    # replace it in README.md

tests/test_fault_reactions.py asserts the reactions and that README.md holds exactly
this table.
"""
import argparse
import re
import sys
from pathlib import Path

import _auv_env

_auv_env.ensure()

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'tests'))

import fault_scenarios  # noqa: E402

BEGIN, END = '<!-- fault-table:begin -->\n', '<!-- fault-table:end -->'


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--write', action='store_true', help='replace the table in README.md')
    args = ap.parse_args(argv)
    table = fault_scenarios.markdown_table()
    if not args.write:
        print(table, end='')
        return 0
    readme = ROOT / 'README.md'
    text = readme.read_text()
    pattern = re.compile(re.escape(BEGIN) + '.*?' + re.escape(END), re.S)
    if not pattern.search(text):
        print(f'fault_table: {readme} has no {BEGIN.strip()} ... {END} block', file=sys.stderr)
        return 2
    readme.write_text(pattern.sub(lambda _: BEGIN + table + END, text))
    print(f'fault_table: wrote {len(fault_scenarios.SCENARIOS)} rows into {readme}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
