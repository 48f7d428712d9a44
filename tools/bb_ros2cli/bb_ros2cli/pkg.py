"""``ros2 pkg list|executables|prefix`` and ``ros2 run`` through the ament index."""

from __future__ import annotations

import argparse
import os
import shlex
import sys

from ament_index_python.packages import (PackageNotFoundError, get_package_prefix,
                                         get_packages_with_prefixes)


def package_names() -> list[str]:
    return sorted(get_packages_with_prefixes().keys())


def executable_paths(package_name: str) -> list[str]:
    """Every executable file under ``<prefix>/lib/<package>`` (PackageNotFoundError if unknown)."""
    base = os.path.join(get_package_prefix(package_name), 'lib', package_name)
    found = []
    for dirpath, dirnames, filenames in os.walk(base):
        dirnames[:] = sorted(d for d in dirnames if not d.startswith('.'))
        for filename in sorted(filenames):
            path = os.path.join(dirpath, filename)
            if os.access(path, os.X_OK):
                found.append(path)
    return found


def _relative_executables(package_name: str) -> list[str]:
    base = os.path.join(get_package_prefix(package_name), 'lib', package_name)
    return sorted(os.path.relpath(p, base) for p in executable_paths(package_name))


def packages_with_executables() -> list[str]:
    out = []
    for name in package_names():
        try:
            if executable_paths(name):
                out.append(name)
        except PackageNotFoundError:
            continue
    return out


# ---------------------------------------------------------------------------------------------
# ros2 pkg
# ---------------------------------------------------------------------------------------------

def add_pkg_arguments(subparsers) -> None:
    p = subparsers.add_parser('list', help='Output a list of available packages')
    p.set_defaults(verb_main=list_main)

    p = subparsers.add_parser('executables', help='Output a list of package specific executables')
    p.add_argument('package_name', nargs='?', help='The package name')
    p.add_argument('--full-path', action='store_true',
                   help='Show the full path of each executable')
    p.set_defaults(verb_main=executables_main)

    p = subparsers.add_parser('prefix', help='Output the prefix path of a package')
    p.add_argument('package_name', help='The package name')
    p.add_argument('--share', action='store_true',
                   help='Show share directory for the package')
    p.set_defaults(verb_main=prefix_main)


def list_main(args):
    for name in package_names():
        print(name)
    return 0


def executables_main(args):
    names = [args.package_name] if args.package_name else package_names()
    for name in sorted(names):
        try:
            paths = executable_paths(name)
        except PackageNotFoundError:
            if args.package_name:
                return 'Package not found'
            continue
        base = os.path.join(get_package_prefix(name), 'lib', name)
        for path in sorted(paths):
            if args.full_path:
                print(path)
            else:
                print(name, os.path.relpath(path, base))
    return 0


def prefix_main(args):
    try:
        prefix = get_package_prefix(args.package_name)
    except PackageNotFoundError:
        return 'Package not found'
    if args.share:
        print(os.path.join(prefix, 'share', args.package_name))
    else:
        print(prefix)
    return 0


# ---------------------------------------------------------------------------------------------
# ros2 run
# ---------------------------------------------------------------------------------------------

def add_run_arguments(parser) -> None:
    parser.add_argument('--prefix', help='Prefix command, which should go before the executable. '
                                         'Command must be wrapped in quotes if it contains spaces '
                                         "(e.g. --prefix 'gdb -ex run --args').")
    parser.add_argument('package_name', help='Name of the ROS package')
    parser.add_argument('executable_name', help='Name of the executable')
    parser.add_argument('argv', nargs=argparse.REMAINDER,
                        help='Pass arbitrary arguments to the executable')
    parser.set_defaults(verb_main=run_main)


def run_main(args):
    try:
        paths = executable_paths(args.package_name)
    except PackageNotFoundError:
        return (f"Package '{args.package_name}' not found\n"
                f"Packages with executables: {', '.join(packages_with_executables())}")
    matches = [p for p in paths if os.path.basename(p) == args.executable_name]
    if len(matches) > 1:
        return 'Multiple executables found:' + ''.join(f'\n- {p}' for p in matches)
    if not matches:
        found = _relative_executables(args.package_name)
        return ('No executable found\n'
                f"Executables of {args.package_name}: {', '.join(found) or '(none)'}")
    cmd = [matches[0], *args.argv]
    if args.prefix is not None:
        cmd = shlex.split(args.prefix) + cmd
    sys.stdout.flush()
    sys.stderr.flush()
    try:
        os.execvp(cmd[0], cmd)
    except OSError as e:
        return f'Failed to run {cmd[0]}: {e}'
    return 0  # not reached
