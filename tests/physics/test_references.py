"""The papers are cited in full once in the package, the same in the README, and by one form in the modules.

The full citations are the reference list of :mod:`gyrocompass_sim.physics`; every physics
module's docstring names its paper as ``Koshlyakov (1962), eq. (x)`` or ``Bashirov (1983),
sec. n``, with the comma, and no physics file writes a citation another way.

The modules that apply the physics (the analysis, the stability report and command, the sweep's
evaluation) hold their docstrings to the same form, and each of their functions that computes a
physical quantity or a standard's check cites its paper and equation, or its standard and clause
(``IMO A.424 4.2.3``, ``ISO 22090-1 3.10``).
"""

import ast
import re
from pathlib import Path

import pytest

import gyrocompass_sim.physics as physics

ROOT = Path(__file__).resolve().parents[2]
README = (ROOT / 'README.md').read_text(encoding='utf-8')
PHYSICS = Path(physics.__file__).parent
PACKAGE = PHYSICS.parent
MODULES = sorted(p for p in PHYSICS.glob('*.py') if p.name != '__init__.py')
CITATION = re.compile(r'(Koshlyakov \(1962\)|Bashirov \(1983\)), (eqs?\.|sec\.) \(?\d')
# A paper named with its year but without the standard form: "Koshlyakov (1962) eq.", "Bashirov 1983".
OTHER_FORM = re.compile(r'(Koshlyakov|Bashirov)( \((1962|1983)\) (eqs?\.|sec\.)| (1962|1983))')
# A paper named before an equation without its year: "Koshlyakov (1.7)", "Koshlyakov 2.4".
NO_YEAR = re.compile(r'(Koshlyakov|Bashirov)(?! \((1962|1983)\))\s+\(?\d')
STANDARD = re.compile(r'(IMO A\.(424|821)|ISO 22090-1) \d')
# The modules that apply the physics, and in each what must cite what: a paper (CITATION) or a
# standard (STANDARD); '' is the module docstring.
APPLIED = {
    'analysis/imo_iso.py': {'': STANDARD, 'Criteria': STANDARD, 'settled_time': STANDARD,
                            '_settling_row': STANDARD, '_settle_point_rows': STANDARD,
                            '_error_after_row': STANDARD, '_under_way_row': STANDARD, 'evaluate': STANDARD},
    'analysis/run_figure.py': {'': CITATION, 'SegmentStability.from_report': CITATION, 'SlowMotionField': CITATION,
                               'predicted_amplitude_rad': CITATION},
    'stability/report.py': {'': CITATION, 'turn_analysis': CITATION, 'nonlinear_model_fields': CITATION,
                            'build_report': CITATION, 'diagnostic_level': CITATION,
                            'segment_omega_range': CITATION, 'segment_report': CITATION},
    'commands/stability.py': {'': CITATION, 'format_table': CITATION},
    'sweep/evaluate.py': {'': CITATION, 'stability_metrics': CITATION, 'report_metrics': STANDARD,
                          'max_error_after_manoeuvres_deg': STANDARD},
}


def docstrings(path: Path) -> dict[str, str]:
    """The docstrings of a module by qualified name ('' the module's), each on one line."""
    tree = ast.parse(path.read_text(encoding='utf-8'))
    out = {'': ast.get_docstring(tree) or ''}

    def visit(node, prefix):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                name = prefix + child.name
                out[name] = ' '.join((ast.get_docstring(child) or '').split())
                visit(child, name + '.')

    visit(tree, '')
    out[''] = ' '.join(out[''].split())
    return out


def reference_list(text: str, heading: str) -> list[str]:
    """The bullets after the line that starts with ``heading``, each joined into one line."""
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(heading))
    bullets: list[str] = []
    for line in lines[start + 1:]:
        if line.startswith('- '):
            bullets.append(line[2:].strip())
        elif bullets and line.startswith('  ') and line.strip():
            bullets[-1] += ' ' + line.strip()
        elif bullets:
            break
    return bullets


def test_the_package_gives_one_full_citation_of_each_paper():
    refs = reference_list(physics.__doc__, 'References')
    assert [r.split(',')[0] for r in refs] == ['V. N. Koshlyakov', 'R. Kh. Bashirov']
    koshlyakov, bashirov = refs
    assert 'Prikladnaya Matematika i Mekhanika (PMM), vol. 26, 1962' in koshlyakov
    assert 'J. Appl. Math. Mech.' in koshlyakov
    assert 'received by the editors 22 December 1983' in bashirov
    # What the sources do not give is said, not left blank.
    assert all('not given in the source' in r for r in refs)


def test_the_readme_gives_the_same_citations():
    assert reference_list(README, '### References') == reference_list(physics.__doc__, 'References')


@pytest.mark.parametrize('path', MODULES, ids=lambda p: p.name)
def test_each_physics_module_cites_its_paper_and_equations(path):
    doc = path.read_text(encoding='utf-8').split('"""')[1]
    assert CITATION.search(doc), f'{path.name}: no "Koshlyakov (1962), eq. ..." or "Bashirov (1983), sec. ..."'


@pytest.mark.parametrize('path', [PHYSICS / '__init__.py', *MODULES], ids=lambda p: p.name)
def test_physics_cites_in_one_form(path):
    assert OTHER_FORM.findall(path.read_text(encoding='utf-8')) == []


@pytest.mark.parametrize('module, name', [(m, n) for m, names in APPLIED.items() for n in names],
                         ids=lambda x: x or 'module')
def test_each_function_that_applies_the_physics_cites_its_source(module, name):
    doc = docstrings(PACKAGE / module).get(name)
    assert doc is not None, f'{module}: no {name or "module"} here any more: update APPLIED'
    form = APPLIED[module][name]
    assert form.search(doc), f'{module}: {name or "the module"} cites no {form.pattern}'


@pytest.mark.parametrize('path', [PHYSICS / '__init__.py', *MODULES, *(PACKAGE / m for m in APPLIED)],
                         ids=lambda p: str(p.relative_to(PACKAGE)))
def test_docstrings_cite_in_one_form(path):
    wrong = [(name or 'module', found.group(0)) for name, doc in docstrings(path).items()
             for pattern in (OTHER_FORM, NO_YEAR) for found in pattern.finditer(doc)]
    assert wrong == []


@pytest.mark.parametrize('text, wrong', [
    ('the roots of Koshlyakov (1962), eq. (2.2)', False),
    ('Bashirov (1983), sec. 5', False),
    ('Koshlyakov (1962) eq. (2.2)', True),
    ('Koshlyakov (1.7)', True),
    ('(Koshlyakov 2.4)', True),
    ('Bashirov 1983, sec. 5', True),
    ("Bashirov's Fig. 3", False),
])
def test_the_form_check_tells_the_forms_apart(text, wrong):
    assert bool(OTHER_FORM.search(text) or NO_YEAR.search(text)) is wrong
