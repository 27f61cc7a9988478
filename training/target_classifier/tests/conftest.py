import os
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "osmesa")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import torch  # noqa: E402,F401  (before MuJoCo's OpenGL, see target_classifier.dataset)
import torchvision  # noqa: E402,F401
