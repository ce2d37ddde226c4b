"""`scripts/campaign.py --replay INDEX --nodes`: one run of the campaign of
campaign_cases flown again as node processes (run_mission.py, lockstep, a bag) with its
drawn vehicle, environment, seed, start and heading law: its step metrics agree with
the offline run's within the stated tolerances."""
import re
import subprocess
import sys

import yaml

from campaign_cases import serial_rows, small_doc
from ros_helpers import ROOT, fresh_domain_id


# The one node-graph test of the campaigns: 30 s to 3 min, by the machine's load (six
# processes started, the 40 s mission flown in lockstep, the bag read back).
def test_replay_in_the_node_graph_agrees_with_the_offline_run(tmp_path):
    path = tmp_path / 'small.yaml'
    path.write_text(yaml.safe_dump(small_doc()))
    r = subprocess.run([sys.executable, str(ROOT / 'scripts/campaign.py'), str(path),
                        '--replay', '1', '--nodes', '--out', str(tmp_path / 'out'),
                        '--domain-id', str(fresh_domain_id())],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    assert 'replay of run 1 in the node graph: every metric within the tolerances' in r.stdout
    # The offline figures it compared with are the campaign's row of run 1.
    row = serial_rows()[1]
    line = re.search(r'^depth\.dive\.settling_s +(\S+) +(\S+)$', r.stdout, re.M)
    assert line and float(line.group(1)) == float(f'{row["depth.dive.settling_s"]:.6g}')
    assert abs(float(line.group(2)) - row['depth.dive.settling_s']) <= 1.0
    # The files it flew (the drawn vehicle is checked to read back exactly) and the bag.
    folder = tmp_path / 'out/replay-1'
    assert (folder / 'vehicle.yaml').exists() and (folder / 'environment.yaml').exists()
    assert (folder / 'nodes/bag').is_dir(), (folder / 'run_mission.log').read_text()
