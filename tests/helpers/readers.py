"""The two independent readers every log must open: Foxglove's indexed reader (@mcap/core
McapIndexedReader from npm, installed test-only into tests/js by scripts/setup.sh with `npm ci`)
and the `rosbags` library; plus the MCAP files of a bag in split order."""
from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

from rosbags.rosbag2 import Reader as RosbagsReader

from track_dyn_ros.io import bag

JS_DIR = Path(__file__).resolve().parents[1] / "js"


def mcap_files(path: Path) -> list[Path]:
    return [path] if path.is_file() else bag.split_files(path)


def foxglove_counts(files: list[Path]) -> list[dict]:
    """Per file: {"ok", "count", "topics" {topic: n}, "ordered", "chunks"} from McapIndexedReader."""
    node = shutil.which("node")
    assert node, "node (Node.js >= 18) is needed for the Foxglove reader test"
    assert (JS_DIR / "node_modules" / "@mcap" / "core").is_dir(), \
        "tests/js/node_modules missing: run scripts/setup.sh (it runs `npm ci` in tests/js)"
    out = subprocess.run([node, str(JS_DIR / "count_messages.mjs"), *map(str, files)],
                         capture_output=True, text=True, timeout=300, check=True)
    return json.loads(out.stdout)


def foxglove_total(path: Path) -> tuple[int, dict[str, int]]:
    """Messages of a bag (file or directory) through the indexed reader; every file must open,
    with its messages in log-time order."""
    results = foxglove_counts(mcap_files(path))
    topics: dict[str, int] = {}
    for result in results:
        assert result["ok"], result
        assert result["ordered"], result
        assert result["chunks"] > 0 or result["count"] == 0, result
        for topic, n in result["topics"].items():
            topics[topic] = topics.get(topic, 0) + n
    return sum(topics.values()), topics


def rosbags_total(path: Path) -> tuple[int, dict[str, int], int]:
    """(messages read, per topic, message_count the bag's metadata claims) through `rosbags`."""
    topics: dict[str, int] = {}
    with RosbagsReader(path) as reader:
        claimed = reader.message_count
        for connection, _, _ in reader.messages():
            topics[connection.topic] = topics.get(connection.topic, 0) + 1
    return sum(topics.values()), topics, claimed
