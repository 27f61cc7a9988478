import os
import sys
from pathlib import Path

import pytest

PKG_ROOT = Path(__file__).resolve().parents[1]
REPO_ROOT = PKG_ROOT.parents[1]
OBJECTS_ROOT = REPO_ROOT / "libs" / "affgrasp_objects"  # the object library the package imports
sys.path[:0] = [str(PKG_ROOT), str(OBJECTS_ROOT)]
os.environ.setdefault("MUJOCO_GL", "osmesa")

URDF = REPO_ROOT / "urdf" / "affgrasp_arm.urdf"
SCENES = REPO_ROOT / "launch_configs" / "scenes"


def only_loopback() -> bool:
    """True inside a network namespace whose only interface is lo (the rule for DDS tests)."""
    try:  # /proc/net/dev follows the network namespace (/sys/class/net may show the host's)
        lines = Path("/proc/net/dev").read_text().splitlines()[2:]
    except OSError:
        return False
    return sorted(line.split(":")[0].strip() for line in lines) == ["lo"]


def pytest_runtest_setup(item):
    """A test marked `dds` fails outside a loopback-only namespace, before it speaks DDS: it is
    neither run where DDS could leave the machine nor passed over."""
    if item.get_closest_marker("dds") and not only_loopback():
        pytest.fail("DDS tests run only inside a network namespace with only lo: "
                    "scripts/netns.sh \"$AFFGRASP_PYTHON\" -m pytest nodes/sim_bridge/tests", pytrace=False)


@pytest.fixture(scope="session")
def urdf_path() -> str:
    return str(URDF)


@pytest.fixture(scope="session")
def scenes_dir() -> Path:
    return SCENES
