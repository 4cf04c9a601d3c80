"""What every benchmark does last: write its figures as JSON into the output folder."""

import json
from pathlib import Path


def write_report(out_dir, name: str, data) -> Path:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{name}.json"
    path.write_text(json.dumps(data, indent=2) + "\n")
    print(f"wrote {path}")
    return path
