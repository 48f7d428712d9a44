"""A minimal PEP 517 / PEP 660 build backend for bb_ros2cli (standard library only).

pip calls it for ``pip install [-e] tools/bb_ros2cli``. It writes a pure-Python wheel:
- ``build_editable``: a ``.pth`` file pointing at this directory (the sources stay editable);
- ``build_wheel``: the ``bb_ros2cli`` package copied in.
Both carry the ``ros2`` console script. Name, version and script are read from pyproject.toml
(only the few keys used here, so no TOML library is needed on Python 3.10).
"""

from __future__ import annotations

import base64
import hashlib
import os
import re
import tarfile
import zipfile

HERE = os.path.dirname(os.path.abspath(__file__))
PACKAGE = 'bb_ros2cli'


def _project() -> dict:
    with open(os.path.join(HERE, 'pyproject.toml'), encoding='utf-8') as f:
        text = f.read()

    def key(name):
        m = re.search(rf'^{name}\s*=\s*"([^"]*)"', text, re.MULTILINE)
        return m.group(1) if m else ''

    scripts = dict(re.findall(r'^(\S+)\s*=\s*"([\w.]+:\w+)"', text.split('[project.scripts]')[-1],
                              re.MULTILINE))
    return {'name': key('name'), 'version': key('version'), 'summary': key('description'),
            'requires_python': key('requires-python'), 'scripts': scripts}


def _dist_info_files(project: dict) -> dict[str, bytes]:
    metadata = (f"Metadata-Version: 2.1\nName: {project['name']}\nVersion: {project['version']}\n"
                f"Summary: {project['summary']}\nRequires-Python: {project['requires_python']}\n")
    wheel = ('Wheel-Version: 1.0\nGenerator: bb_ros2cli _bb_build_backend\n'
             'Root-Is-Purelib: true\nTag: py3-none-any\n')
    entry_points = '[console_scripts]\n' + ''.join(
        f'{name} = {target}\n' for name, target in project['scripts'].items())
    return {'METADATA': metadata.encode(), 'WHEEL': wheel.encode(),
            'entry_points.txt': entry_points.encode(), 'top_level.txt': f'{PACKAGE}\n'.encode()}


def _dist_info_name(project: dict) -> str:
    return f"{project['name']}-{project['version']}.dist-info"


def _write_wheel(wheel_directory: str, files: dict[str, bytes]) -> str:
    project = _project()
    dist_info = _dist_info_name(project)
    for name, data in _dist_info_files(project).items():
        files[f'{dist_info}/{name}'] = data
    records = []
    for path, data in files.items():
        digest = base64.urlsafe_b64encode(hashlib.sha256(data).digest()).rstrip(b'=').decode()
        records.append(f'{path},sha256={digest},{len(data)}')
    records.append(f'{dist_info}/RECORD,,')
    files[f'{dist_info}/RECORD'] = ('\n'.join(records) + '\n').encode()
    filename = f"{project['name']}-{project['version']}-py3-none-any.whl"
    os.makedirs(wheel_directory, exist_ok=True)
    with zipfile.ZipFile(os.path.join(wheel_directory, filename), 'w',
                         compression=zipfile.ZIP_DEFLATED) as zf:
        for path, data in files.items():
            zf.writestr(path, data)
    return filename


def _package_files() -> dict[str, bytes]:
    files = {}
    root = os.path.join(HERE, PACKAGE)
    for dirpath, dirnames, filenames in os.walk(root):
        dirnames[:] = [d for d in dirnames if d != '__pycache__']
        for filename in filenames:
            if filename.endswith('.py'):
                path = os.path.join(dirpath, filename)
                with open(path, 'rb') as f:
                    files[os.path.relpath(path, HERE).replace(os.sep, '/')] = f.read()
    return files


def get_requires_for_build_wheel(config_settings=None):
    return []


def get_requires_for_build_editable(config_settings=None):
    return []


def get_requires_for_build_sdist(config_settings=None):
    return []


def _prepare_metadata(metadata_directory: str) -> str:
    project = _project()
    dist_info = _dist_info_name(project)
    os.makedirs(os.path.join(metadata_directory, dist_info), exist_ok=True)
    for name, data in _dist_info_files(project).items():
        with open(os.path.join(metadata_directory, dist_info, name), 'wb') as f:
            f.write(data)
    return dist_info


def prepare_metadata_for_build_wheel(metadata_directory, config_settings=None):
    return _prepare_metadata(metadata_directory)


def prepare_metadata_for_build_editable(metadata_directory, config_settings=None):
    return _prepare_metadata(metadata_directory)


def build_wheel(wheel_directory, config_settings=None, metadata_directory=None):
    return _write_wheel(wheel_directory, _package_files())


def build_editable(wheel_directory, config_settings=None, metadata_directory=None):
    return _write_wheel(wheel_directory, {f'__editable__.{PACKAGE}.pth': (HERE + '\n').encode()})


def build_sdist(sdist_directory, config_settings=None):
    project = _project()
    base = f"{project['name']}-{project['version']}"
    filename = f'{base}.tar.gz'
    os.makedirs(sdist_directory, exist_ok=True)
    with tarfile.open(os.path.join(sdist_directory, filename), 'w:gz') as tf:
        for name in ('pyproject.toml', '_bb_build_backend.py', 'README.md'):
            path = os.path.join(HERE, name)
            if os.path.exists(path):
                tf.add(path, arcname=f'{base}/{name}')
        for rel in _package_files():
            tf.add(os.path.join(HERE, rel), arcname=f'{base}/{rel}')
    return filename
