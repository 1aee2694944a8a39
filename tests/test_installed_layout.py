"""The colcon install/ tree has the layout a full ROS 2 install (ros2 run, ament index) expects.

For every ament_python package under src/: the ament index marker, share/<pkg>/package.xml,
and one executable under lib/<pkg>/ per console_scripts entry point (what `ros2 run <pkg> <exe>`
resolves). For hb_msgs: the index marker, the generated Python module, and a CDR round trip.
"""
import ast
import os
import pathlib
import subprocess
import xml.etree.ElementTree as ET

import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent
SRC = ROOT / 'src'
INSTALL = ROOT / 'install'


def _build_type(package_xml):
    node = ET.parse(package_xml).getroot().find('export/build_type')
    return None if node is None else (node.text or '').strip()


def _packages(build_type):
    found = []
    for package_xml in sorted(SRC.glob('*/package.xml')):
        if _build_type(package_xml) == build_type:
            name = ET.parse(package_xml).getroot().findtext('name').strip()
            found.append((name, package_xml.parent))
    return found


PYTHON_PACKAGES = _packages('ament_python')


def _console_scripts(pkg_dir):
    """console_scripts names declared in setup.py, or None if entry_points is not a literal."""
    tree = ast.parse((pkg_dir / 'setup.py').read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and getattr(node.func, 'id', None) == 'setup':
            for kw in node.keywords:
                if kw.arg == 'entry_points':
                    try:
                        entry_points = ast.literal_eval(kw.value)
                    except ValueError:
                        return None
                    return sorted(spec.split('=')[0].strip()
                                  for spec in entry_points.get('console_scripts', []))
    return []


def _installed_console_scripts(pkg):
    """console_scripts names from the installed egg-info/dist-info entry_points.txt."""
    names = set()
    pattern = f'python3*/site-packages/{pkg}-*-info/entry_points.txt'
    for ep in (INSTALL / pkg / 'lib').glob(pattern):
        section = None
        for line in ep.read_text().splitlines():
            line = line.strip()
            if line.startswith('['):
                section = line.strip('[]')
            elif section == 'console_scripts' and '=' in line:
                names.add(line.split('=')[0].strip())
    return sorted(names)


def test_python_packages_found():
    names = [name for name, _ in PYTHON_PACKAGES]
    assert 'hb_common' in names, names


@pytest.mark.parametrize('pkg,pkg_dir', PYTHON_PACKAGES, ids=[p for p, _ in PYTHON_PACKAGES])
def test_ament_python_layout(pkg, pkg_dir):
    prefix = INSTALL / pkg
    assert (prefix / 'share/ament_index/resource_index/packages' / pkg).is_file()
    assert (prefix / 'share' / pkg / 'package.xml').is_file()
    installed = _installed_console_scripts(pkg)
    declared = _console_scripts(pkg_dir)
    if declared is None:  # computed entry_points: trust the installed metadata
        declared = installed
    assert declared == installed, f'install/{pkg} is stale: run scripts/setup.sh'
    for exe in declared:
        path = prefix / 'lib' / pkg / exe
        assert path.is_file(), f'{path} missing (setup.cfg install_scripts=$base/lib/{pkg}?)'
        assert os.access(path, os.X_OK), f'{path} not executable'
        shebang = path.read_text().splitlines()[0]
        assert shebang.startswith('#!'), shebang
        interpreter = shebang[2:].split()[0]
        assert os.access(interpreter, os.X_OK), f'{path}: interpreter {interpreter} missing'


@pytest.mark.slow
def test_an_installed_executable_runs_the_way_ros2_run_runs_it():
    # `ros2 run hb_bag bag_recover` runs <prefix>/lib/<pkg>/<exe>, no shell; --help exits by itself.
    exe = INSTALL / 'hb_bag' / 'lib' / 'hb_bag' / 'bag_recover'
    out = subprocess.run([str(exe), '--help'], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith('usage: bag_recover'), out.stdout
    # the interpreter of that executable imports hb_common from install/, not from src/
    interpreter = exe.read_text().splitlines()[0][2:].split()[0]
    probe = subprocess.run([interpreter, str(pathlib.Path(__file__).parent / 'layout_probe.py')],
                           capture_output=True, text=True, timeout=60)
    assert probe.returncode == 0, probe.stderr
    assert pathlib.Path(probe.stdout.strip()).is_relative_to(INSTALL / 'hb_common'), probe.stdout


def test_hb_msgs_layout_and_roundtrip():
    assert (INSTALL / 'hb_msgs/share/ament_index/resource_index/packages/hb_msgs').is_file()
    assert (INSTALL / 'hb_msgs/share/hb_msgs/package.xml').is_file()
    assert (INSTALL / 'hb_msgs/share/ament_index/resource_index/rosidl_interfaces/hb_msgs').is_file()

    from rclpy.serialization import deserialize_message, serialize_message

    import hb_msgs.msg
    from hb_msgs.msg import BearingLoad, RecessPressure, ShaftState, ValveVoltage

    assert pathlib.Path(hb_msgs.msg.__file__).resolve().is_relative_to(INSTALL.resolve())

    msg = ShaftState()
    msg.header.stamp.sec = 12
    msg.header.stamp.nanosec = 345
    msg.header.frame_id = 'bearing'
    msg.displacement = [1.5e-6, -2.0e-6]
    msg.velocity = [3.0e-4, 4.0e-4]
    back = deserialize_message(serialize_message(msg), ShaftState)
    assert back == msg
    assert list(back.displacement) == [1.5e-6, -2.0e-6]

    for cls, field, value in [(RecessPressure, 'pressure', [1e5, 2e5, 3e5, 4e5]),
                              (ValveVoltage, 'voltage', [0.0, 1.0, 2.5, 10.0])]:
        m = cls()
        setattr(m, field, value)
        assert list(getattr(deserialize_message(serialize_message(m), cls), field)) == value

    load = BearingLoad(magnitude=250.0, angle=1.25)
    back = deserialize_message(serialize_message(load), BearingLoad)
    assert (back.magnitude, back.angle) == (250.0, 1.25)


def test_ament_index_finds_project_packages():
    """ros2 run/launch resolve packages through the ament index on AMENT_PREFIX_PATH."""
    from ament_index_python.packages import get_package_prefix, get_package_share_directory

    for pkg in ['hb_msgs'] + [name for name, _ in PYTHON_PACKAGES]:
        assert pathlib.Path(get_package_prefix(pkg)) == INSTALL / pkg
        assert (pathlib.Path(get_package_share_directory(pkg)) / 'package.xml').is_file()
