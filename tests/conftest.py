import os
import sys
from pathlib import Path

# the brute-force reference lives beside the tests
sys.path.insert(0, str(Path(__file__).parent))
os.environ.setdefault("MUJOCO_GL", "egl")
