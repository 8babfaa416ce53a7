"""Repository consistency: quick start, CI script, packaging, config files."""

from pathlib import Path
import re
import xml.etree.ElementTree as ET

import pytest
from shaper_ros import paper
from shaper_ros.design import load_spec
import yaml

ROOT = Path(__file__).resolve().parents[1]


def quick_start_commands() -> list[str]:
    """Return the commands of the README's quick start code blocks."""
    text = (ROOT / 'README.md').read_text()
    section = text.split('## Quick start', 1)[1].split('\n## ', 1)[0]
    return [b.strip() for b in re.findall(r'```bash\n(.*?)```', section,
                                          re.S)]


def test_quick_start_has_exactly_two_commands():
    commands = quick_start_commands()
    assert len(commands) == 2
    assert all('\n' not in c for c in commands)
    assert 'shaper-demo' in commands[0]
    assert 'pytest' in commands[1]


def test_ci_runs_the_readme_test_command():
    ci = (ROOT / '.ci' / 'run').read_text().splitlines()
    assert quick_start_commands()[1] in ci
    assert (ROOT / '.ci' / 'run').stat().st_mode & 0o111


def test_package_xml_follows_ament_python():
    root = ET.parse(ROOT / 'package.xml').getroot()
    assert root.get('format') == '3'
    assert root.findtext('name') == 'shaper_ros'
    assert root.find('export/build_type').text == 'ament_python'
    execs = {e.text for e in root.findall('exec_depend')}
    for dep in ('rclpy', 'std_msgs', 'std_srvs', 'sensor_msgs',
                'python3-numpy', 'python3-scipy'):
        assert dep in execs
    tests = {e.text for e in root.findall('test_depend')}
    assert {'ament_flake8', 'ament_pep257', 'python3-pytest'} <= tests
    assert (ROOT / 'resource' / 'shaper_ros').exists()
    cfg = (ROOT / 'setup.cfg').read_text()
    assert 'script_dir=$base/lib/shaper_ros' in cfg
    assert 'install_scripts=$base/lib/shaper_ros' in cfg


@pytest.mark.parametrize('name, method, design_keys', [
    ('paper_nonrobust', 'time_optimal', {}),
    ('paper_robust', 'robust', {}),
    ('paper_minimax1', 'minimax', paper.MINIMAX1),
    ('paper_minimax2', 'minimax', paper.MINIMAX2),
])
def test_config_files_are_the_paper_benchmark(name, method, design_keys):
    data = yaml.safe_load((ROOT / 'config' / f'{name}.yaml').read_text())
    expected = paper.benchmark_data(method, name, **design_keys)
    final_time = data['design'].pop('final_time', None)
    assert data == expected
    if method == 'minimax':
        # the configs carry the robust design's N Ts at N = 500 (x 1.2 for
        # minimax 2), rounded to 1e-5 s
        factor = 1.0 if name.endswith('1') else paper.MINIMAX2_TIME_FACTOR
        assert final_time == pytest.approx(6.60575 * factor, abs=2e-5)


def test_every_config_file_is_a_valid_spec():
    for path in sorted((ROOT / 'config').glob('*.yaml')):
        data = yaml.safe_load(path.read_text())
        if 'plant' in data:              # design specs (not ROS params)
            assert load_spec(path).name == path.stem
