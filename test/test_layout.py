"""The package's layering, module sizes and imports, read from the source."""

import ast
from pathlib import Path
import sys

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / 'shaper_ros'
MODULES = sorted(PACKAGE.rglob('*.py'))
MAX_LINES = 500
# What the math may use besides the standard library.
DESIGN_THIRD_PARTY = {'numpy', 'scipy', 'highspy', 'yaml'}


def _name(path: Path) -> str:
    rel = path.relative_to(PACKAGE.parent).with_suffix('')
    parts = list(rel.parts)
    if parts[-1] == '__init__':
        parts.pop()
    return '.'.join(parts)


def _imports(path: Path) -> list[tuple[str, list[str]]]:
    """Return (absolute module, imported names) for every import."""
    tree = ast.parse(path.read_text())
    package = _name(path).split('.')
    if path.name != '__init__.py':
        package = package[:-1]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(a.name, []) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - node.level + 1]
                module = '.'.join(base + ([node.module] if node.module
                                          else []))
            else:
                module = node.module
            out.append((module, [a.name for a in node.names]))
    return out


def _top(module: str) -> str:
    return module.split('.')[0]


@pytest.mark.parametrize('path', MODULES, ids=_name)
def test_module_size(path):
    lines = len(path.read_text().splitlines())
    assert lines <= MAX_LINES, f'{_name(path)}: {lines} lines'


@pytest.mark.parametrize('path', MODULES, ids=_name)
def test_no_underscored_names_of_other_modules(path):
    for module, names in _imports(path):
        private = [n for n in names if n.startswith('_')
                   and not n.startswith('__')]
        assert not private, f'{_name(path)} imports {private} of {module}'


@pytest.mark.parametrize('path', sorted((PACKAGE / 'design').rglob('*.py')),
                         ids=_name)
def test_design_imports_only_the_math(path):
    stdlib = sys.stdlib_module_names
    for module, _ in _imports(path):
        if module.startswith('shaper_ros.'):
            assert module.startswith('shaper_ros.design'), module
        else:
            top = _top(module)
            assert top in stdlib or top in DESIGN_THIRD_PARTY, module


@pytest.mark.parametrize(
    'path', sorted((PACKAGE / 'recording').rglob('*.py')), ids=_name)
def test_recording_imports_nothing_of_design(path):
    for module, _ in _imports(path):
        assert not module.startswith('shaper_ros.design'), module
        if module.startswith('shaper_ros.'):
            assert module.startswith('shaper_ros.recording') or \
                module == 'shaper_ros', module


# Lower layers never import the ones above them.
ABOVE = {
    'shaper_ros.interface': ('shaper_ros.nodes', 'shaper_ros.cli',
                             'shaper_ros.bench', 'shaper_ros.analysis'),
    'shaper_ros.analysis': ('shaper_ros.nodes', 'shaper_ros.cli',
                            'shaper_ros.bench'),
    'shaper_ros.nodes': ('shaper_ros.cli', 'shaper_ros.bench'),
    'shaper_ros.cli': ('shaper_ros.bench',),
}


@pytest.mark.parametrize('path', MODULES, ids=_name)
def test_nothing_imports_upward(path):
    name = _name(path)
    for layer, above in ABOVE.items():
        if name == layer or name.startswith(layer + '.'):
            for module, _ in _imports(path):
                assert not module.startswith(above), \
                    f'{name} imports {module}'
