"""These tests share the helpers in tests/helpers/ (harness_helpers.py): that folder
goes on sys.path, as pytest puts a test file's own folder there."""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "helpers"))
