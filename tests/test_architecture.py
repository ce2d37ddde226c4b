"""The architecture the README describes holds:
- every core module it lists (between the core-modules markers) imports without rclpy
  (an import hook refuses rclpy, and the core may not reach it through another module);
- the onboard packages (utm_auv_control, utm_auv_guidance) import and run without the simulator: every
  module of the package imports with utm_auv_sim hidden, and no package.xml of an
  onboard package depends on it."""
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / 'ros2_ws' / 'src'

HIDE = '''
import importlib, importlib.abc, sys
hidden = {hidden!r}
class Hide(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] in hidden:
            raise ImportError(f'{{name}} is hidden')
        return None
sys.meta_path.insert(0, Hide())
sys.path[:0] = {paths!r}
failed = []
for module in {modules!r}:
    try:
        importlib.import_module(module)
    except Exception as exc:
        failed.append(f'{{module}}: {{type(exc).__name__}}: {{exc}}')
print('\\n'.join(failed))
sys.exit(1 if failed else 0)
'''
PATHS = [str(SRC / p) for p in ('utm_auv_common', 'utm_auv_sim', 'utm_auv_control',
                                'utm_auv_guidance', 'utm_auv_bringup', 'utm_auv_campaign')] + \
    [str(ROOT / 'scripts')]
ONBOARD = ('utm_auv_control', 'utm_auv_guidance')


def import_with_hidden(modules, hidden):
    code = HIDE.format(hidden=set(hidden), paths=PATHS, modules=list(modules))
    return subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          timeout=120)


def core_modules() -> list:
    text = (ROOT / 'README.md').read_text()
    block = re.search(r'<!-- core-modules:begin -->(.*?)<!-- core-modules:end -->', text,
                      re.S)
    assert block, 'README.md has no core-modules block'
    paths = re.findall(r'`([\w/]+\.py)`', block.group(1))
    assert len(paths) >= 15, paths
    modules = []
    for p in paths:
        pkg_file = next(SRC.glob(f'*/{p}'), None) or (ROOT / 'scripts' / p)
        assert pkg_file.exists(), f'README lists {p}, which does not exist'
        rel = pkg_file.relative_to(pkg_file.parents[1] if 'ros2_ws' in pkg_file.parts
                                   else pkg_file.parent)
        modules.append('.'.join(rel.with_suffix('').parts))
    return modules


def test_every_core_module_the_readme_lists_imports_no_rclpy():
    modules = core_modules()
    r = import_with_hidden(modules, {'rclpy'})
    assert r.returncode == 0, r.stdout + r.stderr


def test_the_onboard_package_imports_without_the_simulator():
    modules = [f'{name}.{p.stem}' for name in ONBOARD
               for p in sorted((SRC / name / name).glob('*.py')) if p.stem != '__init__']
    assert len(modules) >= 20
    r = import_with_hidden(modules, {'utm_auv_sim'})
    assert r.returncode == 0, r.stdout + r.stderr
    # The check has teeth: a module of the simulator's own does not import so.
    assert import_with_hidden(['utm_auv_sim.plant'], {'utm_auv_sim'}).returncode == 1


def test_no_onboard_package_depends_on_the_simulator():
    for name in (*ONBOARD, 'utm_auv_common'):
        root = ET.parse(SRC / name / 'package.xml').getroot()
        deps = {d.text for d in root if d.tag.endswith('depend')}
        assert 'utm_auv_sim' not in deps, name
    text = '\n'.join(p.read_text() for name in ONBOARD for p in (SRC / name).rglob('*.py')
                     if 'build' not in p.parts)
    assert not re.search(r'^\s*(from|import)\s+utm_auv_sim', text, re.M)
