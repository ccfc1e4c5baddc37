"""The resumable run log of the study sweeps: one JSON line per finished run in DIR/runs.jsonl."""

import json
from pathlib import Path


class RunLog:
    """Finished runs of a sweep in ``folder/runs.jsonl`` (the folder made if missing): ``runs`` those
    read back, :meth:`add` appends one (written at once, so that an interrupted sweep resumes)."""

    def __init__(self, folder):
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.path = self.folder / "runs.jsonl"
        self.runs = [json.loads(x) for x in self.path.read_text().splitlines()] if self.path.exists() else []

    def add(self, run: dict) -> None:
        self.runs.append(run)
        with self.path.open("a") as fh:
            fh.write(json.dumps(run) + "\n")
