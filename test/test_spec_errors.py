# Copyright 2026 shaper_ros maintainers
# Licensed under the Apache License, Version 2.0

"""
Malformed specs: every section's errors name the key and the expectation.

Each case starts from the paper benchmark (valid) and breaks one thing;
spec_from_dict must raise SpecError (a ValueError) with the message
``KEY: expected ..., got ...`` (README, "Design spec reference").
"""

import re

from builders import DELETE, set_path
import pytest

from shaper_ros import paper
from shaper_ros.design import load_spec, spec_from_dict, SpecError

MATRIX_PLANT = {'M': [[1.0, 0.0], [0.0, 1.0]],
                'K': [[1.0, -1.0], [-1.0, 1.0]]}


def _base():
    return paper.benchmark_data('time_optimal', 'errors', intervals=100)


# (id, path, value, key in the message, expected text)
CASES = [
    # -- plant
    ('negative mass', ('plant', 'masses'), [1.0, -1.0], 'plant.masses[1]',
     'a positive number'),
    ('no masses', ('plant', 'masses'), [], 'plant.masses',
     'a non-empty list of positive numbers'),
    ('matrix sizes', ('plant',),
     {'M': [[1.0, 0.0], [0.0, 1.0]], 'K': [[1.0, 0.0, 0.0]] * 3},
     'plant.K', 'a 2x2 matrix'),
    ('M not square', ('plant',), {'M': [[1.0, 0.0]], 'K': [[1.0]]},
     'plant.M', 'a square matrix'),
    ('K not symmetric', ('plant',),
     {'M': [[1.0, 0.0], [0.0, 1.0]], 'K': [[1.0, -1.0], [-0.5, 1.0]]},
     'plant.K', 'a symmetric matrix'),
    ('chain and matrix keys', ('plant',),
     {'masses': [1.0, 1.0], 'springs': [1.0], 'M': [[1.0, 0.0], [0.0, 1.0]]},
     'plant', 'either chain keys'),
    ('force on a missing mass', ('plant', 'force_on'), 3, 'plant.force_on',
     'a mass index in 1..2'),
    ('force vector of zeros', ('plant', 'force_on'), [0.0, 0.0],
     'plant.force_on', 'a mass index in 1..2 or a nonzero vector of 2'),
    ('between one mass', ('plant', 'springs'),
     [{'stiffness': 1.0, 'between': [1, 1]}], 'plant.springs[0].between',
     'two different indices in 0..2'),
    ('between out of range', ('plant', 'springs'),
     [{'stiffness': 1.0, 'between': [1, 5]}], 'plant.springs[0].between',
     'two different indices in 0..2'),
    ('negative stiffness', ('plant', 'springs'), [-1.0], 'plant.springs[0]',
     'a number >= 0'),
    ('unknown plant key', ('plant', 'mass'), [1.0], 'plant', 'only the keys'),
    ('missing plant', ('plant',), DELETE, 'plant',
     'a value (required key)'),
    # -- move
    ('move wrong length', ('move', 'from'), [0.0, 0.0, 0.0], 'move.from',
     'a list of 2 numbers'),
    ('move not at rest', ('move', 'to'), [1.0, 0.0], 'move.to',
     'a rest position'),
    ('move nowhere', ('move', 'to'), [0.0, 0.0], 'move.to',
     'a position different from move.from'),
    ('move without to', ('move',), {'from': [0.0, 0.0]}, 'move',
     'a mapping {from: [...], to: [...]}'),
    # -- input_limit
    ('input limit zero', ('input_limit',), 0, 'input_limit',
     'a positive number'),
    ('input limit negative', ('input_limit',), -1.0, 'input_limit',
     'a positive number'),
    ('input limit string', ('input_limit',), 'fast', 'input_limit',
     'a number'),
    ('input limit infinite', ('input_limit',), float('inf'), 'input_limit',
     'a finite number'),
    # -- constraints
    ('row length', ('constraints', 0, 'output'), [1.0, -1.0],
     'constraints[0].output', 'a list of 4 numbers'),
    ('zero row', ('constraints', 0, 'output'), [0, 0, 0, 0],
     'constraints[0].output', 'a nonzero row over the 4 states'),
    ('negative limit', ('constraints', 0, 'limit'), -0.15,
     'constraints[0].limit', 'a positive number'),
    ('lower above upper', ('constraints', 0, 'limit'), [0.2, 0.1],
     'constraints[0].limit', 'lower < upper'),
    ('lower equals upper', ('constraints', 0, 'limit'), [0.1, 0.1],
     'constraints[0].limit', 'lower < upper'),
    ('three limits', ('constraints', 0, 'limit'), [0.1, 0.2, 0.3],
     'constraints[0].limit', 'a number or [lower, upper]'),
    ('duplicate names', ('constraints',),
     [{'name': 'd', 'output': [1, -1, 0, 0], 'limit': 0.1},
      {'name': 'd', 'output': [0, 0, 1, 0], 'limit': 1.0}],
     'constraints', 'unique names'),
    ('unknown constraint key', ('constraints', 0, 'bound'), 0.1,
     'constraints[0]', 'keys among output, limit, name, objective'),
    ('constraint without limit', ('constraints', 0, 'limit'), DELETE,
     'constraints[0]', 'both output and limit'),
    ('objective not bool', ('constraints', 0, 'objective'), 'yes',
     'constraints[0].objective', 'true or false'),
    # -- design
    ('unknown method', ('design', 'method'), 'fastest', 'design.method',
     'time_optimal | robust | minimax'),
    ('intervals 0', ('design', 'intervals'), 0, 'design.intervals',
     'an integer in 10..200000'),
    ('intervals float', ('design', 'intervals'), 100.0, 'design.intervals',
     'an integer, got 100.0'),
    ('intervals bool', ('design', 'intervals'), True, 'design.intervals',
     'an integer, got True'),
    ('minimax without final_time', ('design', 'method'), 'minimax',
     'design.final_time', 'a positive duration in s'),
    ('robust without uncertainty', ('design', 'method'), 'robust',
     'uncertainty', 'an uncertain parameter (required by the robust'),
    ('time tolerance too big', ('design', 'time_tolerance'), 0.05,
     'design.time_tolerance', 'a relative tolerance <= 0.01'),
    ('bad solver', ('design', 'solver'), 'cplex', 'design.solver',
     'auto | simplex | ipm'),
    ('unknown design key', ('design', 'speed'), 1, 'design',
     'keys among'),
    ('postprocess not bool', ('design', 'postprocess'), 1,
     'design.postprocess', 'true or false'),
    ('polygon with 2 sides', ('design', 'polygon_sides'), 2,
     'design.polygon_sides', 'an integer in 3..64'),
    # -- uncertainty
    ('unknown parameter', ('uncertainty', 'parameter'), 'k7',
     'uncertainty.parameter', "one of ['k1']"),
    ('low above high', ('uncertainty', 'low'), 1.5, 'uncertainty.high',
     'a value above low (1.5)'),
    ('nominal outside range', ('uncertainty',),
     {'parameter': 'k1', 'low': 1.1, 'high': 1.3}, 'uncertainty',
     'a range containing the nominal k1 = 1'),
    ('samples 0', ('uncertainty', 'samples'), 0, 'uncertainty.samples',
     'an integer in 1..10000'),
    ('unknown uncertainty key', ('uncertainty', 'spread'), 0.1,
     'uncertainty', 'keys among parameter, low, high, samples'),
    # -- top level
    ('unknown top-level key', ('extra',), 1, 'spec', 'only the keys'),
    ('bad sweep points', ('evaluation',), {'sweep_points': 1},
     'evaluation.sweep_points', 'an integer in 2..1001'),
]


def _break(case_id, path, value):
    data = set_path(_base(), path, value)
    if case_id == 'robust without uncertainty':
        del data['uncertainty']
    return data


def test_base_spec_is_valid():
    spec = spec_from_dict(_base())
    assert spec.design.intervals == 100
    assert spec.constraints[0].upper == pytest.approx(0.15)


@pytest.mark.parametrize('case_id, path, value, key, expected', CASES,
                         ids=[c[0] for c in CASES])
def test_bad_spec_raises(case_id, path, value, key, expected):
    data = _break(case_id, path, value)
    pattern = '^' + re.escape(f'{key}: expected {expected}')
    with pytest.raises(SpecError, match=pattern) as info:
        spec_from_dict(data)
    err = info.value
    assert isinstance(err, ValueError)
    assert err.key == key
    assert ', got ' in str(err)


def test_chain_plant_and_matrix_plant_agree():
    # the same benchmark by matrices (parameters become scale 'K')
    data = set_path(_base(), ('plant',), MATRIX_PLANT)
    data['uncertainty'] = {'parameter': 'K', 'low': 0.7, 'high': 1.3}
    spec = spec_from_dict(data)
    A_m, B_m = spec.plant.state_space()
    A_c, B_c = spec_from_dict(_base()).plant.state_space()
    assert A_m == pytest.approx(A_c, abs=1e-15)
    assert B_m == pytest.approx(B_c, abs=1e-15)


def test_missing_file(tmp_path):
    path = tmp_path / 'nope.yaml'
    with pytest.raises(SpecError,
                       match='^' + re.escape('file: expected a readable '
                                             'YAML file')) as info:
        load_spec(path)
    assert str(path) in str(info.value)


def test_invalid_yaml(tmp_path):
    path = tmp_path / 'broken.yaml'
    path.write_text('plant: {masses: [1, 1\nmove: ]]\n')
    with pytest.raises(SpecError,
                       match='^' + re.escape('file: expected valid YAML')):
        load_spec(path)


def test_yaml_not_a_mapping(tmp_path):
    path = tmp_path / 'list.yaml'
    path.write_text('- 1\n- 2\n')
    with pytest.raises(SpecError, match='^' + re.escape(
            'spec: expected a mapping')):
        load_spec(path)


def test_yaml_error_in_a_section(tmp_path):
    # a file parses but a section is wrong: the key path is in the message
    path = tmp_path / 'bad_design.yaml'
    path.write_text('plant: {masses: [1.0, 1.0], springs: [1.0]}\n'
                    'move: {from: [0, 0], to: [1, 1]}\n'
                    'input_limit: 1.0\n'
                    'design: {intervals: 5}\n')
    with pytest.raises(SpecError, match='^' + re.escape(
            'design.intervals: expected an integer in 10..200000, got 5')):
        load_spec(path)


def test_file_name_names_the_spec(tmp_path):
    path = tmp_path / 'my_move.yaml'
    path.write_text('plant: {masses: [1.0, 1.0], springs: [1.0]}\n'
                    'move: {from: [0, 0], to: [1, 1]}\n'
                    'input_limit: 1.0\n')
    assert load_spec(path).name == 'my_move'
