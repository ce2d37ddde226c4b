"""Make an entry script runnable as plain `python3 scripts/NAME.py` from anywhere:
outside the project environment it re-executes itself through `./auv exec`, which sets
up the virtual environment and the colcon workspace on first use."""
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def ensure():
    if os.environ.get('UTM_AUV_ENV') == str(ROOT) or os.environ.get('AMENT_PREFIX_PATH', '').find(
            'utm_auv_msgs') >= 0 and _importable():
        return
    script = os.path.abspath(sys.argv[0])
    os.execv('/bin/bash', ['bash', str(ROOT / 'auv'), 'exec', 'python', script, *sys.argv[1:]])


def _importable():
    try:
        import utm_auv_msgs  # noqa: F401
        import utm_auv_sim  # noqa: F401
        return True
    except ImportError:
        return False
