"""Every parameter a node declares is documented in exactly one place.

The declarations are read from the code: each console script of a
``catheter_*/setup.py`` is a node when its module (or a catheter function or
class it calls, such as ``declare_robot_model``) calls
``catheter_common.params.declare_parameters(node, SPECS)``, whose ``SPECS``
(a dict of ``Param``, or an expression of module-level names) is evaluated
in that module, or ``node.declare_parameter('name', ...)``.

The documentation is read from the Markdown files git knows:

- A **parameter table** is a table whose header's first cell is
  ``parameter``. Each body row documents the parameters its first cell
  names in backticks (one row may name several: `` `home_service`,
  `estop_service` ``).
- A table belongs to the section of the nearest heading above it. The
  section headed ``<node> parameters`` (``### sim_node parameters``) is
  that node's own, and there is exactly one per node.
- A set of parameters several nodes share (the robot description, which
  ``ROBOT_PARAMETERS`` declares alike in kinematics_node, task_node, ...)
  is documented once, in a section of its own (``### Robot description
  parameters`` in catheter_kinematics/README.md), and each of those
  nodes' sections links to it (``[robot description](...#robot-description-parameters)``).
  The link is what tells the test, as it tells the reader, that the shared
  section documents that node's parameters too.

A node's parameter counts as shared when another node declares the very
same ``Param`` object; only a shared parameter is documented by a linked
section. So sim_node's own ``backlash`` (its rack's play, a ``Param`` of
its own) must be in sim_node's section although the robot description it
links to has a ``backlash`` row too.

The rules: each declared parameter has exactly one row among its node's
section and, when shared, the sections it links to; a row of a node's
section names only that node's parameters; a row of a shared section names
a parameter that a node linking to it shares; every parameter table belongs
to some node; and the links of a node's section lead to existing sections.

Pure: the node modules are imported (nothing runs, no ROS context) and
their source parsed.
"""

import ast
import importlib
import inspect
import posixpath
import re
import subprocess
import sys
import types
from collections import Counter, defaultdict
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import pytest

from catheter_common.params import declare_parameters

ROOT = Path(__file__).resolve().parents[2]

# -- declarations: read from the code --------------------------------------------------

_CONSOLE_SCRIPT = re.compile(r"['\"]\s*(\w+)\s*=\s*([\w.]+):\w+\s*['\"]")


def console_scripts():
    """executable -> module, from every ``catheter_*/setup.py``."""
    scripts = {}
    for setup in sorted(ROOT.glob('catheter_*/setup.py')):
        scripts.update(_CONSOLE_SCRIPT.findall(setup.read_text()))
    return scripts


def _resolve(expression, namespace):
    """The object a call's function expression names in ``namespace``, or None."""
    if isinstance(expression, ast.Name):
        return namespace.get(expression.id)
    if isinstance(expression, ast.Attribute):
        owner = _resolve(expression.value, namespace)
        return getattr(owner, expression.attr, None) if isinstance(owner, types.ModuleType) else None
    return None


def _ours(thing):
    return (inspect.isfunction(thing) or inspect.isclass(thing)) and \
        getattr(thing, '__module__', '').startswith('catheter_')


def _namespace_of(thing):
    return thing.__globals__ if inspect.isfunction(thing) else vars(sys.modules[thing.__module__])


@lru_cache(maxsize=None)
def _definitions(path):
    """qualified name -> the def or class node, of every definition in a source file."""
    found = {}

    def visit(node, prefix):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                name = prefix + child.name
                found[name] = child
                inner = '.<locals>.' if not isinstance(child, ast.ClassDef) else '.'
                visit(child, name + inner)
            else:
                visit(child, prefix)
    visit(ast.parse(Path(path).read_text()), '')
    return found


def _definition(thing):
    """The AST of a function or class of ours, or None when it was made at run time."""
    path = getattr(sys.modules.get(thing.__module__), '__file__', None)
    return _definitions(path).get(thing.__qualname__) if path else None


def declarations_in(tree, namespace, where, seen):
    """name -> Param (None for a plain ``declare_parameter``) of every declaration reachable from ``tree``."""
    found = {}
    for call in (node for node in ast.walk(tree) if isinstance(node, ast.Call)):
        function = _resolve(call.func, namespace)
        if function is declare_parameters:
            source = ast.unparse(call.args[1])
            try:
                specs = eval(compile(ast.Expression(call.args[1]), where, 'eval'), namespace)
            except NameError as exc:
                raise AssertionError(f'{where}: declare_parameters(..., {source}): {exc}; this test '
                                     'reads module-level names only') from None
            found.update(specs)
        elif isinstance(call.func, ast.Attribute) and call.func.attr == 'declare_parameter':
            name = call.args[0]
            assert isinstance(name, ast.Constant) and isinstance(name.value, str), \
                f'{where}: declare_parameter({ast.unparse(name)}, ...): this test reads literal names only'
            found[name.value] = None
        elif _ours(function) and function not in seen:
            seen.add(function)
            definition = _definition(function)
            if definition is not None:  # None: made at run time (a namedtuple), declares nothing
                found.update(declarations_in(definition, _namespace_of(function), function.__qualname__, seen))
    return found


@lru_cache(maxsize=None)
def declared_parameters():
    """node (its executable) -> {parameter name: Param or None}, for every node that declares one."""
    nodes = {}
    for executable, module_name in console_scripts().items():
        module = importlib.import_module(module_name)
        tree = ast.parse(Path(module.__file__).read_text())
        declared = declarations_in(tree, vars(module), module_name, set())
        if declared:
            nodes[executable] = declared
    return nodes


def shared_parameters(nodes):
    """{(node, name)} of the parameters whose Param object another node declares too."""
    declarers = Counter(id(spec) for declared in nodes.values() for spec in declared.values()
                        if spec is not None)
    return {(node, name) for node, declared in nodes.items() for name, spec in declared.items()
            if spec is not None and declarers[id(spec)] > 1}


# -- documentation: read from the Markdown files ------------------------------------------

_HEADING = re.compile(r'^(#{1,6})\s+(.*?)\s*#*\s*$')
_FENCE = re.compile(r'^\s*(```|~~~)')
_LINK = re.compile(r'\[[^\]]*\]\(\s*<?([^)\s>]+)>?\s*\)')
_BACKTICKED = re.compile(r'`([^`]+)`')
_NAME = re.compile(r'^[A-Za-z_]\w*$')


def slug(heading):
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    text = re.sub(r'[^\w\- ]', '', heading.strip().lower())
    return text.replace(' ', '-')


@dataclass
class Section:
    path: str       # repository-relative Markdown file
    title: str      # the heading, backticks removed
    anchor: str
    line: int
    rows: list = field(default_factory=list)    # (line, [parameter names]) of its parameter tables
    links: list = field(default_factory=list)   # (line, path, anchor) of its links to Markdown sections

    @property
    def where(self):
        return f'{self.path}:{self.line} "{self.title}"'


def _cells(line):
    return [cell.strip() for cell in line.strip().strip('|').split('|')]


def _is_table_line(line):
    return line.lstrip().startswith('|')


def sections_of(path, text):
    """The sections of one Markdown file, with their parameter-table rows and links."""
    lines = text.splitlines()
    sections = [Section(path, '', '', 0)]   # what precedes the first heading
    anchors = Counter()
    fenced = False
    number = 0
    while number < len(lines):
        line = lines[number]
        number += 1
        if _FENCE.match(line):
            fenced = not fenced
            continue
        if fenced:
            continue
        heading = _HEADING.match(line)
        if heading:
            title = heading.group(2).replace('`', '')
            base = slug(title)
            anchor = f'{base}-{anchors[base]}' if anchors[base] else base  # a repeated heading's: -1, -2, ...
            anchors[base] += 1
            sections.append(Section(path, title, anchor, number))
            continue
        section = sections[-1]
        for target in _LINK.findall(line):
            if re.match(r'^[a-z]+:', target):
                continue  # a URL
            file_part, _, anchor = target.partition('#')
            if file_part and not file_part.endswith('.md'):
                continue
            linked = posixpath.normpath(posixpath.join(posixpath.dirname(path), file_part)) if file_part else path
            section.links.append((number, linked, anchor))
        if (_is_table_line(line) and number < len(lines) and _is_table_line(lines[number])
                and _cells(line)[0].lower() == 'parameter'):
            number += 1  # the delimiter row
            while number < len(lines) and _is_table_line(lines[number]):
                first = _cells(lines[number])[0]
                names = [name for name in _BACKTICKED.findall(first) if _NAME.match(name)]
                section.rows.append((number + 1, names))
                number += 1
    return sections


def markdown_files():
    listed = subprocess.run(['git', 'ls-files', '-z', '--cached', '--others', '--exclude-standard', '*.md'],
                            cwd=ROOT, check=True, capture_output=True).stdout.decode().split('\0')
    return sorted(path for path in set(listed) if path and (ROOT / path).is_file())


@lru_cache(maxsize=None)
def documented_sections():
    return tuple(section for path in markdown_files()
                 for section in sections_of(path, (ROOT / path).read_text()))


# -- the rules -----------------------------------------------------------------------------------


def parameter_doc_problems(nodes, sections):
    """What is wrong with the documentation of ``nodes``' parameters in ``sections``, as lines of text."""
    problems = []
    by_anchor = {(section.path, section.anchor): section for section in sections}
    shared = shared_parameters(nodes)
    linking = defaultdict(set)   # shared section -> the nodes whose section links to it
    own_sections = set()
    for node, declared in sorted(nodes.items()):
        own = [section for section in sections if section.title == f'{node} parameters']
        if len(own) != 1:
            problems.append(f'{node}: {len(own)} sections headed "{node} parameters" '
                            f'({", ".join(s.where for s in own) or "none"}); expected one')
            continue
        own = own[0]
        own_sections.add(id(own))
        linked = []
        for line, path, anchor in own.links:
            target = by_anchor.get((path, anchor))
            if target is None:
                problems.append(f'{own.path}:{line}: link to {path}#{anchor}: no such section')
            elif target.rows and target is not own and all(target is not s for s in linked):
                linked.append(target)
                linking[id(target)].add(node)
        counts = Counter(name for _, names in own.rows for name in names)
        for section in linked:
            counts.update(name for _, names in section.rows for name in names if (node, name) in shared)
        for name in sorted(declared):
            if counts[name] != 1:
                places = [own.where] + [s.where for s in linked if (node, name) in shared]
                problems.append(f'{node}: parameter {name!r} documented {counts[name]} times '
                                f'(in {", ".join(places)}); expected once')
        for line, names in own.rows:
            for name in names:
                if name not in declared:
                    problems.append(f'{own.path}:{line}: {node} declares no parameter {name!r}')
    for section in sections:
        if not section.rows or id(section) in own_sections:
            continue
        if id(section) not in linking:
            problems.append(f'{section.where}: a parameter table that no node\'s parameter section links to')
            continue
        for line, names in section.rows:
            for name in names:
                if not any((node, name) in shared for node in linking[id(section)]):
                    problems.append(f'{section.path}:{line}: no node linking here '
                                    f'({", ".join(sorted(linking[id(section)]))}) shares a parameter {name!r}')
    return problems


def test_every_declared_parameter_is_documented_once():
    problems = parameter_doc_problems(declared_parameters(), documented_sections())
    assert not problems, '\n'.join(problems)


def test_the_declarations_are_found():
    nodes = declared_parameters()
    assert {'kinematics_node', 'driver_node', 'sim_node', 'joystick_node', 'keyboard_node',
            'navigator_node', 'task_node', 'scripted_operator'} <= set(nodes)
    assert {'segment_lengths', 'rate', 'insertion_joint', 'tip_feedback'} <= set(nodes['kinematics_node'])
    # sim_node's robot description is declared in a method, from a filtered dict
    assert 'segment_lengths' in nodes['sim_node'] and 'rack_travel' in nodes['sim_node']
    shared = shared_parameters(nodes)
    assert ('task_node', 'segment_lengths') in shared and ('keyboard_node', 'handover_timeout') in shared
    assert ('sim_node', 'backlash') not in shared and ('kinematics_node', 'command_timeout') not in shared


# -- the rules on small documents ---------------------------------------------------------------

SPEC_A, SPEC_B, SHARED = object(), object(), object()
NODES = {'a_node': {'rate': SPEC_A, 'size': SHARED}, 'b_node': {'rate': SPEC_B, 'size': SHARED}}

GOOD = """\
# Nodes

## a_node parameters

| parameter | default |
| --- | --- |
| `rate` | 1 |

and the [shared ones](#shared-parameters).

### b_node parameters

| parameter | default |
| --- | --- |
| `rate` | 2, unlike `a_node`'s `size` |

Also [the shared ones](#shared-parameters), [elsewhere](other.md#intro) and [a site](https://ros.org).

```
## size parameters   (in a code block: no heading)
```

## Shared parameters

| parameter | meaning |
| --- | --- |
| `size` | how big |
"""


def problems_of(text, nodes=NODES):
    sections = sections_of('docs/x.md', text) + sections_of('docs/other.md', '# Intro\n')
    return parameter_doc_problems(nodes, sections)


def test_the_rules_accept_good_docs():
    assert problems_of(GOOD) == []


def test_a_parameter_missing_from_the_docs_fails():
    problems = problems_of(GOOD.replace('| `rate` | 1 |\n', ''))
    assert problems == ["a_node: parameter 'rate' documented 0 times (in docs/x.md:3 \"a_node parameters\"); "
                        'expected once']


def test_a_parameter_documented_twice_fails():
    assert any("'rate' documented 2 times" in p for p in problems_of(GOOD.replace(
        '| `rate` | 1 |', '| `rate` | 1 |\n| `rate` | again |')))
    # a shared parameter also in a node's own table
    assert any("b_node: parameter 'size' documented 2 times" in p for p in problems_of(GOOD.replace(
        '| `rate` | 2,', '| `size` | 3 |\n| `rate` | 2,')))


def test_a_shared_parameter_counts_only_through_a_link():
    problems = problems_of(GOOD.replace('and the [shared ones](#shared-parameters).', ''))
    assert any("a_node: parameter 'size' documented 0 times" in p for p in problems)


def test_a_row_without_a_declaration_fails():
    assert any("a_node declares no parameter 'speed'" in p for p in problems_of(GOOD.replace(
        '| `rate` | 1 |', '| `rate` | 1 |\n| `speed` | 3 |')))
    assert any("shares a parameter 'rate'" in p for p in problems_of(GOOD.replace(
        '| `size` | how big |', '| `size` | how big |\n| `rate` | no |')))


def test_a_missing_or_twice_headed_node_section_fails():
    assert problems_of(GOOD.replace('### b_node parameters', '### b_node'))[0].startswith(
        'b_node: 0 sections headed "b_node parameters"')
    assert any('2 sections headed "a_node parameters"' in p
               for p in problems_of(GOOD + '\n## a_node parameters\n'))


def test_a_table_of_nobody_and_a_broken_link_fail():
    assert any('no node\'s parameter section links to' in p
               for p in problems_of(GOOD + '\n## Other\n\n| parameter | x |\n| --- | --- |\n| `rate` | 1 |\n'))
    assert any('link to docs/x.md#shared: no such section' in p
               for p in problems_of(GOOD.replace('(#shared-parameters).', '(#shared).')))


def test_a_second_link_to_the_same_shared_section_counts_once():
    assert problems_of(GOOD.replace('and the [shared ones](#shared-parameters).',
                                    'and the [shared ones](#shared-parameters), [again](#shared-parameters).')) == []


def test_a_repeated_heading_gets_a_numbered_anchor():
    assert [s.anchor for s in sections_of('x.md', '# A\n## Notes\n## Notes\n## Notes\n')] == [
        '', 'a', 'notes', 'notes-1', 'notes-2']


@pytest.mark.parametrize('heading, anchor', [
    ('Robot description parameters', 'robot-description-parameters'),
    ('`sim_node` parameters', 'sim_node-parameters'),
    ('Stopping a node: SIGINT, SIGTERM', 'stopping-a-node-sigint-sigterm'),
    ('A lossy (or congested) link', 'a-lossy-or-congested-link'),
])
def test_slug(heading, anchor):
    assert slug(heading.replace('`', '')) == anchor
