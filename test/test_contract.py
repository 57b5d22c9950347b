"""The topic contract: consistent with the code's signal records, and documented in the README."""
from pathlib import Path

from mr_halfcar_ros.contract import SENSOR_TOPICS, load_contract, markdown_table
from mr_halfcar_ros.signals import GroundTruth


def test_contract_names_match_the_signal_records():
    c = load_contract()
    assert c["truth"].names == GroundTruth.names()
    assert c["current_cmd"].names == ("i_f", "i_r")
    assert all(c[k].qos_name == "sensor_data" for k in SENSOR_TOPICS)
    assert c["truth"].qos.reliability == "reliable"
    assert c["current_cmd"].qos.reliability == "reliable"


def test_readme_carries_the_current_contract_table():
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    assert markdown_table() in readme, "regenerate the README table: contract.markdown_table()"
