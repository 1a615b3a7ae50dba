"""Regenerate the committed JSON Schema of mrcr-scene/1 from the pydantic models.

Usage: python tools/write_schema.py   (tests/test_scene.py checks it is current)
"""

from __future__ import annotations

import json
from pathlib import Path

from mrcr_ompl.scene import scene_json_schema

SCHEMA_PATH = Path(__file__).resolve().parent.parent / "mrcr_ompl" / "schemas" / "mrcr-scene-1.schema.json"

if __name__ == "__main__":
    SCHEMA_PATH.write_text(json.dumps(scene_json_schema(), indent=2, sort_keys=True) + "\n")
    print(SCHEMA_PATH)
