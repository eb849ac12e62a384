"""Write resources/models/head_landmarks.json: MediaPipe's landmarks on the reference head.

    .venv/bin/python tools/calibrate-landmarks.py
"""

import json

from hairstudio.head import HeadModel
from hairstudio.photos.calibration import LANDMARKS_FILE, calibrate_landmarks

result = calibrate_landmarks(HeadModel.reference())
LANDMARKS_FILE.write_text(json.dumps(result) + "\n", encoding="utf-8")
print(f"wrote {LANDMARKS_FILE}: {len(result['indices'])} landmarks, spread between the "
      f"renders {1000 * result['spread']:.2f} mm")
