"""docs/ros.md lists every parameter (the table generated from the node's parameter table),
every topic and every message of the node."""
from pathlib import Path

from track_dyn_ros import node_params
from track_dyn_ros.io import processor

DOC = (Path(__file__).resolve().parents[1] / "docs" / "ros.md").read_text()


def test_docs_list_every_parameter_topic_and_message():
    assert node_params.markdown_table() in DOC
    for topic in (processor.MEASUREMENT_SET_TOPIC, processor.DECAY_RATE_TOPIC, processor.TRACK_ESTIMATE_TOPIC,
                  processor.DISCREPANCY_REPORT_TOPIC, processor.DIAGNOSE_REQUEST_TOPIC, processor.DIAGNOSTICS_TOPIC):
        assert f"| `{topic}` |" in DOC, topic
    for message in sorted(p.stem for p in (Path(__file__).resolve().parents[1] / "msg_defs" / "msg").glob("*.msg")):
        assert f"**{message}**" in DOC, message
