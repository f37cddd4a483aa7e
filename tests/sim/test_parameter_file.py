"""Parameter files read with rcl's rules: what the batch mode reads is what a node gets from rcl."""

import math

import pytest

from gyrocompass_sim.sim.parameter_file import ParameterFileError, read_parameter_file

# name: YAML text of the value. Each is read by rcl (through a node's --params-file) and here.
SCALARS = {
    'exponent_without_point': '1e1', 'octal': '010', 'hex': '0x10', 'not_octal': '08', 'y': 'y', 'No': 'No',
    'tilde': '~', 'null': 'null', 'dot_inf': '.inf', 'minus_dot_INF': '-.INF', 'quoted_number': '"1.5"',
    'single_quoted_yes': "'yes'", 'underscores': '1_000', 'overflow': '1e999', 'underflow': '1e-400',
    'plus': '+5', 'inf_word': 'inf', 'nan_word': 'nan', 'hex_float': '0x1p3', 'past_int64': '99999999999999999999',
    'point_after': '1.', 'point_before': '.5', 'binary': '0b101', 'plain_text': 'koshlyakov',
    'doubles': '[1.0, 2.5]', 'strings': '[cruise, turn]', 'integers': '[1, 2]', 'empty_list': '[]',
}


def file_of(tmp_path, node='probe', values=SCALARS):
    path = tmp_path / 'params.yaml'
    path.write_text(f'{node}:\n  ros__parameters:\n' + ''.join(f'    {k}: {v}\n' for k, v in values.items()))
    return path


@pytest.fixture(scope='module')
def both_readings(tmp_path_factory):
    """(rcl's reading through a node's parameter overrides, this module's reading) of SCALARS."""
    rclpy = pytest.importorskip('rclpy')
    from rclpy.node import Node

    path = file_of(tmp_path_factory.mktemp('params'))
    context = rclpy.context.Context()
    rclpy.init(args=['--ros-args', '--params-file', str(path)], context=context)
    try:
        node = Node('probe', context=context)
        rcl = {name: p.value for name, p in node._parameter_overrides.items()}
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
    return rcl, read_parameter_file(path, 'probe')


def same(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    if hasattr(a, 'tolist'):
        a = a.tolist()
    return type(a) is type(b) and a == b if not isinstance(a, list) else list(a) == list(b)


@pytest.mark.parametrize('name', sorted(SCALARS))
def test_a_value_reads_as_rcl_reads_it(both_readings, name):
    rcl, ours = both_readings
    if rcl.get(name) is None:  # rcl leaves it unset (an empty list): no value, the default applies
        assert name not in ours
    else:
        assert same(list(rcl[name]) if isinstance(rcl[name], (list, tuple)) else rcl[name], ours[name]), \
            (rcl[name], ours[name])


def test_duration_1e1_is_ten_seconds_for_the_batch_mode_too(tmp_path):
    from gyrocompass_sim.sim.scenario import load_scenario

    path = file_of(tmp_path, 'gyrocompass_node', {'duration_s': '1e1'})
    assert load_scenario(path).duration_s == 10.0


@pytest.mark.parametrize('text, message', [
    ('probe:\n  ros__parameters:\n    a: [1.0, 2]\n', 'a list mixes double and integer values'),
    ('probe:\n  ros__parameters:\n    a:\n', 'line 3: no value'),
    ('probe:\n  ros__parameters:\n    a: &x 1\n    b: *x\n', 'an alias (*x)'),
    ('probe:\n  ros__parameters:\n    a: [[1.0], [2.0]]\n', 'a list of lists or of mappings'),
    ('other_node:\n  ros__parameters:\n    a: 1\n', 'section applies to /probe (sections: other_node)'),
    ('', 'expected a mapping of node names'),
])
def test_what_rcl_refuses_is_refused_with_one_line(tmp_path, text, message):
    path = tmp_path / 'bad.yaml'
    path.write_text(text)
    with pytest.raises(ParameterFileError) as err:
        read_parameter_file(path, 'probe')
    assert message in str(err.value) and len(str(err.value).splitlines()) == 1, str(err.value)
    assert str(err.value).startswith(str(path)), str(err.value)


# Section names against the nodes they apply to: what rclpy (7.1, Jazzy) applies is what is read here.
SECTIONS = ('gyrocompass_node', '/gyrocompass_node', '/**', '/**/gyrocompass_node', '/*/gyrocompass_node',
            '/gyro2/gyrocompass_node', '/gyro2/*', '/*/*', '/**/*', 'other_node', '/**/other_node', '/a/**')
NODES = ('/gyrocompass_node', '/gyro2/gyrocompass_node', '/a/b/gyrocompass_node')


@pytest.fixture(scope='module')
def applied_by_rclpy(tmp_path_factory):
    """node -> the sections (by index into SECTIONS) whose parameter rclpy gives that node."""
    rclpy = pytest.importorskip('rclpy')
    from rclpy.node import Node

    path = tmp_path_factory.mktemp('sections') / 'params.yaml'
    path.write_text(''.join(f'{name}:\n  ros__parameters:\n    s{i}: {i}\n' for i, name in enumerate(SECTIONS)))
    applied = {}
    for fqn in NODES:
        namespace, name = fqn.rsplit('/', 1)
        context = rclpy.context.Context()
        rclpy.init(args=['--ros-args', '--params-file', str(path)], context=context)
        try:
            node = Node(name, namespace=namespace or '/', context=context)
            applied[fqn] = {int(p[1:]) for p in node._parameter_overrides}
            node.destroy_node()
        finally:
            rclpy.shutdown(context=context)
    return applied


@pytest.mark.parametrize('fqn', NODES)
@pytest.mark.parametrize('index', range(len(SECTIONS)), ids=SECTIONS)
def test_a_section_applies_to_the_nodes_rclpy_applies_it_to(applied_by_rclpy, fqn, index):
    from gyrocompass_sim.sim.parameter_file import sections_for

    tree = {name: {'ros__parameters': {}} for name in SECTIONS}
    assert (SECTIONS[index] in sections_for(tree, fqn)) == (index in applied_by_rclpy[fqn])


def test_sections_merge_in_file_order_as_rclpy_merges_them(tmp_path):
    path = tmp_path / 'p.yaml'
    path.write_text('/**/probe:\n  ros__parameters:\n    a: 1\n    b: 1\n'
                    '/**:\n  ros__parameters:\n    a: 2\n')
    assert read_parameter_file(path, '/probe') == {'a': 2, 'b': 1}
