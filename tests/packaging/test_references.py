"""Every reference in the repository resolves inside the repository.

A user reads a clone: a file it cites must be in it. Over the files git
knows (tracked, or new and not ignored; binary files and the golden bags
skipped) these tests fail, naming file and line, when

- a file cites something outside the repository (the old design file, a
  sibling folder) or a ticket of an issue tracker;
- a Markdown link to a local file points at nothing;
- a repository path cited in prose (Markdown, Python comments and
  docstrings, YAML, Makefile, shell) does not exist (a ROS interface name of
  ours, ``catheter_msgs/CatheterState``, must name an interface file);
- a dotted module path of our packages cited in prose is no module (or the
  module has no such attribute);
- prose runs a script of ``bench/`` or ``tests/`` by its path although it
  imports its own package, so that it runs only with ``python -m``;
- prose says ``ros2 run <package> <executable>`` (or names an executable's
  ``lib/<package>/<executable>`` path) for one of our packages that has no
  such entry point: a node that moved package must be cited where it is.

Pure and fast: no ROS, no import of the modules checked (attributes are
read from their source).
"""

import ast
import importlib.util
import io
import posixpath
import re
import subprocess
import tokenize
from functools import lru_cache
from pathlib import Path

from tools import bootstrap

ROOT = Path(__file__).resolve().parents[2]
SELF = Path(__file__).resolve().relative_to(ROOT).as_posix()  # quotes the patterns it forbids
SKIPPED_FOLDERS = ('tests/replay/golden/',)  # recorded bags and their metadata

# Paths that exist only at run time, which the prose names as outputs (a folder ends in /).
RUNTIME_OUTPUTS = (
    'build/bench/results.json',  # make bench writes it (bench.run_all --out)
    'demo_output/',              # make demo writes a folder per session into it
    'build/soak/',               # make soak writes results.json and logs/ into it
    'build/eval/',               # make eval writes results.json and its figures into it
)

# -- files --------------------------------------------------------------------


@lru_cache(maxsize=None)
def git_files():
    """Repository-relative paths of the files git tracks, or would (new and not ignored), on disk."""
    listed = subprocess.run(['git', 'ls-files', '-z', '--cached', '--others', '--exclude-standard'],
                            cwd=ROOT, check=True, capture_output=True).stdout.decode().split('\0')
    return tuple(sorted(path for path in set(listed) if path and (ROOT / path).is_file()))


def repository_files():
    """The files whose text is checked."""
    return [path for path in git_files() if not path.startswith(SKIPPED_FOLDERS)]


@lru_cache(maxsize=None)
def text_of(path):
    """The file's text, or None for a binary file."""
    data = (ROOT / path).read_bytes()
    if b'\0' in data:
        return None
    try:
        return data.decode('utf-8')
    except UnicodeDecodeError:
        return None


@lru_cache(maxsize=None)
def existing_paths():
    """Every file git knows and every folder above one, repository-relative."""
    paths = set()
    for path in git_files():
        paths.add(path)
        parent = posixpath.dirname(path)
        while parent:
            paths.add(parent)
            parent = posixpath.dirname(parent)
    return frozenset(paths)


def top_level_folders(paths):
    """The first component of every path that has a folder, and of every run-time output."""
    return sorted({path.split('/', 1)[0] for path in (*paths, *RUNTIME_OUTPUTS) if '/' in path})


def text_files():
    return [(path, text_of(path)) for path in repository_files() if text_of(path) is not None]


# -- extraction: pure functions of a text ---------------------------------------

FORBIDDEN = [
    (re.compile(r'DESIGN\.md'), 'cites a design file outside the repository (use docs/design.md)'),
    (re.compile(r'\.\./shared\b'), 'cites a folder outside the repository'),
    (re.compile(r'\bissues?\s+#?\d+', re.IGNORECASE), 'cites an issue'),
    # a bare ticket number; an upstream project's, such as DynamixelSDK#584, is a public reference
    (re.compile(r'(?<![\w&/#])#\d+\b'), 'cites a ticket'),
    (re.compile(r'\bthe issue\b', re.IGNORECASE), 'cites an issue ("the issue")'),
]


def forbidden_mentions(text):
    """(line, why) for each line that mentions something outside the repository or a ticket."""
    found = []
    for number, line in enumerate(text.splitlines(), 1):
        reasons = [why for pattern, why in FORBIDDEN if pattern.search(line)]
        if reasons:
            found.append((number, reasons[0]))
    return found


_LINK = re.compile(r'!?\[[^\]]*\]\(\s*<?([^)\s>]+)>?(?:\s+"[^"]*")?\s*\)')
_URL = re.compile(r'^(?:https?|mailto):', re.IGNORECASE)


def markdown_links(text):
    """(line, target) of every inline link or image whose target is a local path."""
    return [(number, target) for number, line in enumerate(text.splitlines(), 1)
            for target in _LINK.findall(line)
            if not _URL.match(target) and not target.startswith('#')]


_PATH_CHARS = r'[\w.\-/<>*{}$]'


def cited_paths(text, folders):
    """(line, token) of every path that starts with a top-level folder, or with ./ or ../."""
    tops = '|'.join(re.escape(folder) for folder in sorted(folders, key=len, reverse=True))
    pattern = re.compile(rf'(?<![\w./~$-])((?:(?:{tops})/|\.\.?/){_PATH_CHARS}*)')
    found = []
    for number, line in enumerate(text.splitlines(), 1):
        for token in pattern.findall(line):
            if any(mark in token for mark in ('<', '>', '*', '{', '}', '$', '...')):
                continue  # a placeholder, not a path
            token = token.rstrip('.-')
            if token not in ('./', '../'):
                found.append((number, token))
    return found


def python_prose(source):
    """(line, text) of the comments and docstrings (every bare string statement) of Python source."""
    lines = source.splitlines()
    prose = []
    for token in tokenize.generate_tokens(io.StringIO(source).readline):
        if token.type == tokenize.COMMENT:
            prose.append((token.start[0], token.string))
    for node in ast.walk(ast.parse(source)):
        if (isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant)
                and isinstance(node.value.value, str)):
            prose.extend((number, lines[number - 1])
                         for number in range(node.lineno, node.end_lineno + 1))
    return sorted(prose)


def is_shell_or_make(path, text):
    name = posixpath.basename(path)
    first = text.split('\n', 1)[0]
    return (name == 'Makefile' or name.endswith(('.mk', '.sh', '.bash'))
            or (first.startswith('#!') and re.search(r'\b(ba|da)?sh\b', first) is not None))


def prose_of(path, text):
    """(line, text) of what a file says to a reader, or [] for a kind of file not checked.

    Markdown, YAML, Makefiles and shell scripts whole; Python's comments and docstrings.
    """
    if path.endswith('.py'):
        return python_prose(text)
    if path.endswith(('.md', '.yaml', '.yml')) or is_shell_or_make(path, text):
        return list(enumerate(text.splitlines(), 1))
    return []


def resolve(token, citing_folder):
    """Repository-relative candidates for a cited path: from the root, and from the citing folder."""
    token = token.split('#', 1)[0]
    candidates = [posixpath.normpath(posixpath.join(citing_folder, token))]
    if not token.startswith(('./', '../')):
        candidates.insert(0, posixpath.normpath(token))
    return candidates


# A ROS interface name: catheter_msgs/CatheterState, catheter_msgs/msg/CatheterState, maybe .field
_INTERFACE = re.compile(r'^(\w+)/(?:(msg|srv|action)/)?([A-Z]\w*)(?:\.\w+)?$')


def interface_files(token):
    """The files a ROS interface name may mean, or [] for a token that is no such name."""
    match = _INTERFACE.match(token)
    if not match:
        return []
    package, kind, name = match.groups()
    return [f'{package}/{k}/{name}.{k}' for k in ([kind] if kind else ['msg', 'srv', 'action'])]


def is_runtime_output(path):
    """Whether ``path`` (normalised) is a run-time output or inside an output folder."""
    return any(path == output.rstrip('/') or (output.endswith('/') and path.startswith(output))
               for output in RUNTIME_OUTPUTS)


def path_problem(token, citing_folder, exists):
    """None when the cited path exists (``exists(relative path)``), else what is wrong.

    A ROS interface name of ours (``catheter_msgs/CatheterState``) must name an interface file.
    """
    candidates = resolve(token, citing_folder) + interface_files(token)
    if any(is_runtime_output(candidate) for candidate in candidates):
        return None
    if any(not candidate.startswith('..') and (candidate == '.' or exists(candidate))
           for candidate in candidates):
        return None
    return f'{token}: no such file or folder in the repository'


_RUN_BY_PATH = re.compile(r'\bpython3?\s+((?:[\w.-]+/)+[\w.-]+\.py)\b')


def scripts_run_by_path(text):
    """(line, path) of every ``python path/to/script.py`` in a text."""
    return [(number, path) for number, line in enumerate(text.splitlines(), 1)
            for path in _RUN_BY_PATH.findall(line)]


def run_by_path_problem(script, source, is_package):
    """None when ``python <script>`` can run, else how to run it.

    A script inside a root-level package (``bench/``, ``tests/``) that imports
    that package fails when run by path: only ``python -m`` puts the root on sys.path.
    """
    top = script.split('/', 1)[0]
    if not is_package(top):
        return None
    tree = ast.parse(source)
    imported = {alias.name.split('.')[0] for node in ast.walk(tree) if isinstance(node, ast.Import)
                for alias in node.names}
    imported |= {node.module.split('.')[0] for node in ast.walk(tree)
                 if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module}
    if top not in imported:
        return None
    return f'python {script} cannot import {top}: run it as python -m {script[:-3].replace("/", ".")}'


def dotted_modules(text, packages):
    """(line, name) of every dotted name that starts with one of our Python packages."""
    tops = '|'.join(re.escape(package) for package in packages)
    # not followed by a placeholder: catheter_common.names.MODE_* checks catheter_common.names
    pattern = re.compile(rf'(?<![\w./-])((?:{tops})(?:\.[A-Za-z_]\w*)+)(?![\w*<{{])')
    return [(number, name.rstrip('.')) for number, line in enumerate(text.splitlines(), 1)
            for name in pattern.findall(line)]


def defined_names(tree_body):
    """Names a module or class body defines: functions, classes, assignments, imports."""
    names = set()
    for node in tree_body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif isinstance(node, ast.Assign):
            names.update(t.id for target in node.targets for t in ast.walk(target)
                         if isinstance(t, ast.Name))
        elif isinstance(node, (ast.AnnAssign, ast.AugAssign)) and isinstance(node.target, ast.Name):
            names.add(node.target.id)
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            names.update((alias.asname or alias.name).split('.')[0] for alias in node.names)
        elif isinstance(node, (ast.If, ast.Try)):
            names |= defined_names(node.body + getattr(node, 'orelse', [])
                                   + [n for h in getattr(node, 'handlers', []) for n in h.body])
    return names


def find_module(name):
    """The spec of module ``name``, or None (only its parent packages are imported)."""
    try:
        return importlib.util.find_spec(name)
    except (ImportError, ValueError):
        return None


def module_problem(name):
    """None when ``name`` is a module, or a module's attribute (a class's too); else what is wrong."""
    parts = name.split('.')
    for cut in range(len(parts), 0, -1):
        spec = find_module('.'.join(parts[:cut]))
        if spec is not None:
            break
    else:
        return f'{name}: no such module'
    rest = parts[cut:]
    if not rest:
        return None
    if cut == 1 or spec.origin is None or not spec.origin.endswith('.py'):
        return f'{name}: no module {".".join(parts[:2])}'
    body = ast.parse(Path(spec.origin).read_text()).body
    if rest[0] not in defined_names(body):
        return f'{name}: {".".join(parts[:cut])} has no {rest[0]}'
    classes = {node.name: node for node in body if isinstance(node, ast.ClassDef)}
    if len(rest) > 1 and rest[0] in classes and rest[1] not in defined_names(classes[rest[0]].body):
        return f'{name}: {rest[0]} has no {rest[1]}'
    return None


def python_packages(paths):
    """Our importable top-level packages: ``<pkg>/<pkg>/__init__.py`` or ``<folder>/__init__.py``."""
    packages = set()
    for path in paths:
        parts = path.split('/')
        if len(parts) == 3 and parts[0] == parts[1] and parts[2] == '__init__.py':
            packages.add(parts[0])
        elif len(parts) == 2 and parts[1] == '__init__.py':
            packages.add(parts[0])
    return sorted(packages)


# -- the rules over the repository --------------------------------------------------


def _fail_with(problems):
    assert not problems, '\n'.join(problems)


def test_nothing_cites_outside_the_repository_or_a_ticket():
    _fail_with([f'{path}:{number}: {why}' for path, text in text_files() if path != SELF
                for number, why in forbidden_mentions(text)])


def test_markdown_links_resolve():
    exists = existing_paths().__contains__
    problems = []
    for path, text in text_files():
        if path.endswith('.md'):
            for number, target in markdown_links(text):
                problem = path_problem(target, posixpath.dirname(path), exists)
                if problem:
                    problems.append(f'{path}:{number}: link {problem}')
    _fail_with(problems)


def test_cited_paths_exist():
    exists = existing_paths().__contains__
    folders = top_level_folders(existing_paths())
    problems = []
    for path, text in text_files():
        for number, line in prose_of(path, text):
            for _, token in cited_paths(line, folders):
                problem = path_problem(token, posixpath.dirname(path), exists)
                if problem:
                    problems.append(f'{path}:{number}: {problem}')
    _fail_with(problems)


def test_cited_modules_resolve():
    packages = python_packages(existing_paths())
    problems = []
    for path, text in text_files():
        for number, line in prose_of(path, text):
            for _, name in dotted_modules(line, packages):
                problem = module_problem(name)
                if problem:
                    problems.append(f'{path}:{number}: {problem}')
    _fail_with(problems)


def test_scripts_run_by_path_can_run():
    exists = existing_paths().__contains__
    problems = []
    for path, text in text_files():
        for number, line in prose_of(path, text):
            for _, script in scripts_run_by_path(line):
                if exists(script) and script.endswith('.py') and text_of(script) is not None:
                    problem = run_by_path_problem(script, text_of(script),
                                                  lambda top: exists(f'{top}/__init__.py'))
                    if problem:
                        problems.append(f'{path}:{number}: {problem}')
    _fail_with(problems)


ROS2_RUN = re.compile(r'ros2 run (catheter_\w+) (\w+)')
LIB_PATH = re.compile(r'\blib/(catheter_\w+)/(\w+)\b')
CONSOLE_SCRIPT = re.compile(r"['\"](\w+) = [\w.]+:\w+['\"]")


def ros2_runs(text):
    """(line, package, executable) of each ``ros2 run`` and ``lib/<package>/<executable>`` of ours."""
    return [(number, package, executable) for number, line in enumerate(text.splitlines(), 1)
            for pattern in (ROS2_RUN, LIB_PATH) for package, executable in pattern.findall(line)]


def entry_points(package):
    """The console scripts a package's setup.py declares (None: no such package)."""
    setup = ROOT / package / 'setup.py'
    return set(CONSOLE_SCRIPT.findall(setup.read_text())) if setup.is_file() else None


def ros2_run_problem(package, executable, entry_points_of=entry_points):
    executables = entry_points_of(package)
    if executables is None:
        return f'ros2 run {package} {executable}: no package {package}'
    if executable not in executables:
        owners = [p for p in bootstrap.PYTHON_PACKAGES if executable in (entry_points_of(p) or ())]
        return (f'ros2 run {package} {executable}: {package} has no executable {executable}'
                + (f' (it is in {", ".join(owners)})' if owners else ''))
    return None


def test_ros2_run_names_an_executable_of_its_package():
    problems = []
    for path, text in text_files():
        if not path.endswith(('.md', '.py', '.yaml', '.yml')) or path == SELF:
            continue
        for number, package, executable in ros2_runs(text):
            problem = ros2_run_problem(package, executable)
            if problem:
                problems.append(f'{path}:{number}: {problem}')
    _fail_with(problems)


# -- the extractors on small strings ---------------------------------------------------


def test_ros2_runs_and_their_problems():
    text = 'run `ros2 run catheter_sim sim_node --ros-args` or\n.venv/lib/catheter_bringup/task_node, ros2 run rviz2 rviz2'
    assert ros2_runs(text) == [(1, 'catheter_sim', 'sim_node'), (2, 'catheter_bringup', 'task_node')]
    scripts = {'catheter_sim': {'sim_node'}, 'catheter_bringup': {'task_node'}}.get
    assert ros2_run_problem('catheter_sim', 'sim_node', scripts) is None
    assert 'no package catheter_nothing' in ros2_run_problem('catheter_nothing', 'x', scripts)
    assert ros2_run_problem('catheter_sim', 'task_node', scripts).endswith('(it is in catheter_bringup)')


def test_forbidden_mentions():
    assert forbidden_mentions('fine\nsee issue #12\nand #7 too\nDynamixelSDK#584 is upstream') == [
        (2, 'cites an issue'), (3, 'cites a ticket')]
    assert [why for _, why in forbidden_mentions('as the issue says')] == ['cites an issue ("the issue")']
    assert forbidden_mentions('docs/design.md, colour #1f77b4, rclpy#1389') == []
    assert len(forbidden_mentions('the old ' + 'DESIGN' + '.md\nand ../' + 'shared/x')) == 2


def test_markdown_links():
    text = ('[a](../docs/design.md#the-kinematic-model) [b](https://ros.org) [c](#local)\n'
            '![d](img.png "title") [e](mailto:x@y.z)')
    assert markdown_links(text) == [(1, '../docs/design.md#the-kinematic-model'), (2, 'img.png')]


def test_cited_paths():
    text = ('run `tests/replay/golden/<session>/` or tests/harness.py, and ./x/y.\n'
            'not share/catheter_sim/config nor bench/... nor $(ros2 pkg prefix tests)/share')
    assert cited_paths(text, ['tests', 'bench', 'catheter_sim']) == [
        (1, 'tests/harness.py'), (1, './x/y')]


def test_python_prose():
    source = '"""Module doc, tests/a.py."""\nx = "tests/not_prose.py"  # a comment\n'
    assert python_prose(source) == [(1, '"""Module doc, tests/a.py."""'), (2, '# a comment')]


def test_path_problem():
    exists = {'tests', 'tests/harness.py', 'docs', 'docs/design.md'}.__contains__
    assert path_problem('tests/harness.py', 'catheter_sim', exists) is None
    assert path_problem('../docs/design.md#safety-rules', 'tests', exists) is None
    assert path_problem('./harness.py', 'tests', exists) is None
    assert path_problem('build/bench/results.json', '', exists) is None
    assert path_problem('demo_output/20250101-120000/session.png', '', exists) is None
    assert path_problem('build/bench/result.json', '', exists) is not None
    assert path_problem('tests/missing.py', '', exists) == \
        'tests/missing.py: no such file or folder in the repository'
    assert path_problem('../../outside/x', 'tests', exists) is not None
    exists = {'catheter_msgs/msg/CatheterState.msg'}.__contains__
    assert path_problem('catheter_msgs/CatheterState.active_limits', '', exists) is None
    assert path_problem('catheter_msgs/msg/CatheterState', '', exists) is None
    assert path_problem('catheter_msgs/Catheter', '', exists) is not None


def test_module_problem():
    assert dotted_modules('use tests.harness.Probe, not tests.harnesses.', ['tests']) == [
        (1, 'tests.harness.Probe'), (1, 'tests.harnesses')]
    assert dotted_modules('tests.harness.MODE_*, tests.x.<name>', ['tests']) == [
        (1, 'tests.harness'), (1, 'tests.x')]
    assert module_problem('tests.harness') is None
    assert module_problem('tests.harness.Probe') is None
    assert module_problem('tests.harness.Probe.collect') is None
    assert module_problem('tests.harness.NoSuchThing') is not None
    assert module_problem('tests.harness.Probe.no_such_method') is not None
    assert module_problem('tests.no_such_module') is not None


def test_run_by_path_problem():
    assert scripts_run_by_path('  .venv/bin/python bench/run_all.py --quick; python3 tools/b.py') == [
        (1, 'bench/run_all.py'), (1, 'tools/b.py')]
    is_package = {'bench', 'tools'}.__contains__
    assert run_by_path_problem('bench/run_all.py', 'from bench import stats', is_package) == (
        'python bench/run_all.py cannot import bench: run it as python -m bench.run_all')
    assert run_by_path_problem('tools/b.py', 'import os', is_package) is None
    assert run_by_path_problem('catheter_sim/x.py', 'import catheter_sim', is_package) is None
