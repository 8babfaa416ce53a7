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
def test_config_files_are_the_paper_benchmark(request, name, method,
                                              design_keys):
    data = yaml.safe_load((ROOT / 'config' / f'{name}.yaml').read_text())
    expected = paper.benchmark_data(method, name, **design_keys)
    final_time = data['design'].pop('final_time', None)
    assert data == expected
    if method == 'minimax':
        # Section 6: minimax 1 runs for the robust design's tf, minimax 2
        # 20 % longer.  The paper's robust tf = 6.5924 s is (N - 1) Ts at
        # N = 500; the move lasts N Ts = 6.5924 * 500 / 499 s.  Within the
        # 0.05 % agreement asked of final times: the 4 printed digits alone
        # (+-5e-5 s) are tighter than the paper's own search resolution (the
        # robust design here gives (N - 1) Ts = 6.59253 s).
        factor = 1.0 if name.endswith('1') else paper.MINIMAX2_TIME_FACTOR
        assert final_time == pytest.approx(6.5924 * 500 / 499 * factor,
                                           rel=5e-4)
        # and the robust design's N Ts at N = 500 as designed now (x 1.2),
        # rounded to 1e-5 s, up to the resolution of its tf search
        robust = request.getfixturevalue('robust')
        assert robust.intervals == 500
        resolution = robust.spec.design.time_tolerance * robust.final_time
        assert final_time == pytest.approx(robust.final_time * factor,
                                           abs=5e-6 + resolution * factor)


def test_every_config_file_is_a_valid_spec():
    for path in sorted((ROOT / 'config').glob('*.yaml')):
        data = yaml.safe_load(path.read_text())
        if 'plant' in data:              # design specs (not ROS params)
            assert load_spec(path).name == path.stem


def test_readme_documents_every_node_parameter():
    from shaper_ros.nodes.parameters import SPEC_PARAMETERS
    from shaper_ros.nodes.plant_simulator import SIM_PARAMETERS
    from shaper_ros.nodes.shaper_node import NODE_PARAMETERS
    text = (ROOT / 'README.md').read_text()
    for p in SPEC_PARAMETERS + NODE_PARAMETERS + SIM_PARAMETERS:
        assert f'| `{p.name}` |' in text, p.name


def test_shaper_params_file_is_the_benchmark():
    from shaper_ros.nodes.parameters import parameters_from_spec
    data = yaml.safe_load((ROOT / 'config' / 'shaper.yaml').read_text())
    params = data['/**']['ros__parameters']
    expected = parameters_from_spec(paper.BENCHMARK)
    for key, value in expected.items():
        if value == []:
            # empty arrays are left out of the file (the default is empty;
            # rcl's YAML parser cannot type an empty list)
            assert key not in params
            continue
        assert params[key] == value, key


@pytest.mark.parametrize('name', ['paper_nonrobust', 'paper_robust',
                                  'paper_minimax1', 'three_mass_damped'])
def test_parameters_round_trip_specs(name):
    from shaper_ros.design import spec_from_dict
    from shaper_ros.nodes.parameters import (parameters_from_spec,
                                             SPEC_PARAMETERS, spec_data)
    spec = load_spec(ROOT / 'config' / f'{name}.yaml')
    values = {p.name: p.default for p in SPEC_PARAMETERS}
    values['uncertainty.parameter'] = ''
    values.update(parameters_from_spec(spec.to_dict()))
    again = spec_from_dict(spec_data(values, spec.name))
    assert again.plant.describe() == spec.plant.describe()
    assert again.design == spec.design
    assert again.uncertainty == spec.uncertainty
    assert [c.name for c in again.constraints] == \
        [c.name for c in spec.constraints]
    for a, b in zip(again.constraints, spec.constraints):
        assert list(a.row) == list(b.row) and a.upper == b.upper
