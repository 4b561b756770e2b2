import sys
from pathlib import Path

# the shared scene helpers (vision_scenes.py) sit beside the tests (pytest runs in importlib mode)
sys.path.insert(0, str(Path(__file__).parent))
