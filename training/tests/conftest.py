import os
import sys
from pathlib import Path

import pytest
import torch
import torchvision  # noqa: F401  (before MuJoCo: importing torchvision after an OSMesa render segfaults)

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault("MUJOCO_GL", "osmesa")
torch.set_num_threads(min(2, torch.get_num_threads()))


@pytest.fixture(autouse=True)
def _seed():
    torch.manual_seed(0)
