"""Run a ROS 2 XML launch file where `ros2 launch` is not installed (the PyPI-wheel world).

The launch files in the packages' `launch/` folders are the one description of the graph:
`ros2 launch` reads them on a full Jazzy install, and this module reads the same files
to start the same executables with the same parameters and remappings, so CI and the
main job never keep a second copy of the graph.

Supported subset of the launch XML format (what the project's files use):
  <launch>, <arg name= default= [description=]>, <let name= value=>,
  <include file=> with <arg name= value=> children,
  <group [if=|unless=]> with optional <push-ros-namespace namespace=>,
  <node pkg= exec= [name=] [namespace=] [args=] [output=] [if=|unless=]> with
      <param from=> / <param name= value=> and <remap from= to=> children,
  substitutions $(var NAME), $(find-pkg-share PKG), $(env NAME [DEFAULT]).
Anything else is an error naming the element, not silently ignored.

    python -m tiltwing_common.launch_xml tiltwing_sim sim.launch.xml plant_mode:=rig
"""
from dataclasses import dataclass, field
import os
from pathlib import Path
import re
import shlex
import sys
from typing import Dict, List, Optional
import xml.etree.ElementTree as ET

_SUBST = re.compile(r'\$\((\w[\w-]*)\s*([^()]*)\)')


class LaunchError(RuntimeError):
    """The launch file uses something this reader does not support, or is wrong."""


@dataclass
class NodeAction:
    """One process to start: the executable, its ROS arguments, and where it came from."""

    package: str
    executable: str
    name: Optional[str] = None
    namespace: str = ''
    params_files: List[str] = field(default_factory=list)
    params: Dict[str, str] = field(default_factory=dict)
    remaps: List[tuple] = field(default_factory=list)
    args: List[str] = field(default_factory=list)
    #: on_exit="shutdown": the whole launch ends when this process exits (as ros2 launch).
    shutdown_on_exit: bool = False

    def executable_path(self) -> str:
        from ament_index_python.packages import get_package_prefix
        path = Path(get_package_prefix(self.package)) / 'lib' / self.package / self.executable
        if not path.exists():
            raise LaunchError(f'executable {self.executable!r} not found in package '
                              f'{self.package!r} ({path})')
        return str(path)

    def ros_args(self) -> List[str]:
        out = ['--ros-args']
        if self.name:
            out += ['-r', f'__node:={self.name}']
        if self.namespace:
            out += ['-r', f'__ns:={self.namespace}']
        for f in self.params_files:
            out += ['--params-file', f]
        for k, v in self.params.items():
            out += ['-p', f'{k}:={v}']
        for a, b in self.remaps:
            out += ['-r', f'{a}:={b}']
        return out

    def command(self, python: Optional[str] = None) -> List[str]:
        """argv to start this node; `python` runs the entry script with that interpreter."""
        exe = self.executable_path()
        head = [python, exe] if python else [exe]
        return head + self.args + self.ros_args()

    @property
    def label(self) -> str:
        return self.name or self.executable


def _pkg_share(pkg: str) -> str:
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    try:
        return get_package_share_directory(pkg)
    except PackageNotFoundError:
        raise LaunchError(f'package {pkg!r} not found (is the workspace built and sourced?)') from None


class _Context:
    def __init__(self, args: Dict[str, str]):
        self.vars: Dict[str, str] = dict(args)
        self.namespace = ''

    def subst(self, text: Optional[str], where: str) -> str:
        if text is None:
            return ''

        def one(m):
            kind, rest = m.group(1), m.group(2).strip()
            if kind == 'var':
                if rest not in self.vars:
                    raise LaunchError(f'{where}: launch argument {rest!r} is not set')
                return self.vars[rest]
            if kind == 'find-pkg-share':
                return _pkg_share(rest)
            if kind == 'env':
                parts = rest.split(maxsplit=1)
                return os.environ.get(parts[0], parts[1] if len(parts) > 1 else '')
            raise LaunchError(f'{where}: substitution $({kind}) is not supported here')
        prev = None
        while prev != text:  # nested substitutions resolve inside out
            prev, text = text, _SUBST.sub(one, text)
        return text

    def truthy(self, el: ET.Element, where: str) -> bool:
        for attr, want in (('if', True), ('unless', False)):
            if attr in el.attrib:
                v = self.subst(el.attrib[attr], where).strip().lower()
                if v not in ('true', 'false', '1', '0'):
                    raise LaunchError(f'{where}: {attr}={v!r} must be true or false')
                if (v in ('true', '1')) != want:
                    return False
        return True


def load(path: str, args: Optional[Dict[str, str]] = None) -> List[NodeAction]:
    """Read a launch file (and what it includes) into the list of nodes it starts."""
    ctx = _Context(args or {})
    nodes: List[NodeAction] = []
    _walk_file(Path(path), ctx, nodes, given=set((args or {}).keys()))
    return nodes


def _walk_file(path: Path, ctx: _Context, nodes: List[NodeAction], given: set):
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise LaunchError(f'cannot read launch file {path}: {exc}') from None
    if root.tag != 'launch':
        raise LaunchError(f'{path}: root element must be <launch>, not <{root.tag}>')
    _walk(root, ctx, nodes, path, given)


def _walk(el: ET.Element, ctx: _Context, nodes: List[NodeAction], path: Path, given: set):
    for child in el:
        where = f'{path.name}: <{child.tag}>'
        if child.tag == 'arg':
            name = child.attrib['name']
            # As ros2 launch's DeclareLaunchArgument: the default applies only when the
            # configuration is not set yet (given here, or by an including file).
            if name not in given and name not in ctx.vars:
                if 'default' not in child.attrib:
                    raise LaunchError(f'{where}: argument {name!r} has no default and was not given')
                ctx.vars[name] = ctx.subst(child.attrib['default'], where)
        elif child.tag == 'let':
            ctx.vars[child.attrib['name']] = ctx.subst(child.attrib['value'], where)
        elif child.tag == 'include':
            if not ctx.truthy(child, where):
                continue
            inc = _Context({})
            inc.vars = dict(ctx.vars)
            inc.namespace = ctx.namespace
            passed = set()
            for a in child:
                if a.tag != 'arg':
                    raise LaunchError(f'{where}: <{a.tag}> inside <include> is not supported')
                inc.vars[a.attrib['name']] = ctx.subst(a.attrib['value'], where)
                passed.add(a.attrib['name'])
            _walk_file(Path(ctx.subst(child.attrib['file'], where)), inc, nodes, passed | given)
        elif child.tag == 'group':
            if not ctx.truthy(child, where):
                continue
            saved_ns, saved_vars = ctx.namespace, dict(ctx.vars)
            _walk(child, ctx, nodes, path, given)
            ctx.namespace, ctx.vars = saved_ns, saved_vars
        elif child.tag == 'push-ros-namespace':
            ns = ctx.subst(child.attrib['namespace'], where).strip('/')
            ctx.namespace = f'{ctx.namespace.rstrip("/")}/{ns}' if ns else ctx.namespace
        elif child.tag == 'node':
            if ctx.truthy(child, where):
                nodes.append(_node(child, ctx, where))
        else:
            raise LaunchError(f'{where}: element not supported by this launch reader')


_ATTRS = {
    'node': {'pkg', 'exec', 'name', 'namespace', 'args', 'output', 'if', 'unless', 'on_exit'},
    'param': {'from', 'name', 'value'},
    'remap': {'from', 'to'},
}


def _check_attrs(el: ET.Element, where: str):
    extra = set(el.attrib) - _ATTRS[el.tag]
    if extra:
        raise LaunchError(f'{where}: attribute(s) {sorted(extra)} of <{el.tag}> not supported by this reader')


def _node(el: ET.Element, ctx: _Context, where: str) -> NodeAction:
    a = el.attrib
    _check_attrs(el, where)
    on_exit = a.get('on_exit', '')
    if on_exit not in ('', 'shutdown'):
        raise LaunchError(f"{where}: on_exit={on_exit!r}: only 'shutdown' is supported")
    ns_attr = ctx.subst(a.get('namespace', ''), where)
    if ns_attr.startswith('/'):  # absolute: pushed namespaces do not apply (launch_ros)
        full_ns = ns_attr.strip('/')
    else:
        full_ns = '/'.join(p for p in (ctx.namespace.strip('/'), ns_attr.strip('/')) if p)
    node = NodeAction(package=ctx.subst(a['pkg'], where), executable=ctx.subst(a['exec'], where),
                      name=ctx.subst(a.get('name'), where) or None,
                      namespace=('/' + full_ns) if full_ns else '',
                      args=shlex.split(ctx.subst(a.get('args', ''), where)),
                      shutdown_on_exit=on_exit == 'shutdown')
    for c in el:
        if c.tag in _ATTRS:
            _check_attrs(c, where)
        if c.tag == 'param':
            if 'from' in c.attrib:
                f = ctx.subst(c.attrib['from'], where)
                if not Path(f).is_file():
                    raise LaunchError(f'{where}: parameter file {f} does not exist')
                node.params_files.append(f)
            else:
                node.params[c.attrib['name']] = ctx.subst(c.attrib['value'], where)
        elif c.tag == 'remap':
            node.remaps.append((ctx.subst(c.attrib['from'], where), ctx.subst(c.attrib['to'], where)))
        else:
            raise LaunchError(f'{where}: <{c.tag}> inside <node> is not supported')
    return node


def resolve(package: str, launch_file: str) -> str:
    """Path of `launch_file` in `package`'s installed launch folder (or a path as given)."""
    p = Path(launch_file)
    if p.is_file():
        return str(p)
    return str(Path(_pkg_share(package)) / 'launch' / launch_file)


def parse_launch_args(items: List[str]) -> Dict[str, str]:
    out = {}
    for it in items:
        if ':=' not in it:
            raise LaunchError(f'launch argument {it!r} must be NAME:=VALUE')
        k, v = it.split(':=', 1)
        out[k] = v
    return out


def main(argv: Optional[List[str]] = None) -> int:
    """`ros2 launch`-like entry: start every node of the file, stop them all on Ctrl-C/SIGTERM.

    Ends when a node marked on_exit="shutdown" exits (returning its exit code, so a failed
    client fails the command), or when every node has exited (the first non-zero code).
    """
    import signal
    from .processes import ProcessGroup

    def _term(*_):
        raise KeyboardInterrupt
    signal.signal(signal.SIGTERM, _term)
    argv = list(sys.argv[1:] if argv is None else argv)
    if len(argv) < 2 or argv[0] in ('-h', '--help'):
        print(__doc__)
        return 0 if argv and argv[0] in ('-h', '--help') else 2
    try:
        nodes = load(resolve(argv[0], argv[1]), parse_launch_args(argv[2:]))
    except LaunchError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
    with ProcessGroup() as group:
        procs = [group.start(n.label, n.command(sys.executable)) for n in nodes]
        decisive = [p for p, n in zip(procs, nodes) if n.shutdown_on_exit]
        return group.wait(decisive)


if __name__ == '__main__':
    sys.exit(main())
