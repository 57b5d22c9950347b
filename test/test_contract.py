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


def test_a_truth_vector_out_of_the_records_order_is_refused(tmp_path):
    """signals.GroundTruth is the one list of truth fields: a contract naming them in another
    order is refused when it is loaded."""
    import pytest
    import yaml

    from mr_halfcar_ros.config import config_path
    data = yaml.safe_load(config_path("topics.yaml").read_text())
    names = data["topics"]["truth"]["names"]
    names[0], names[1] = names[1], names[0]
    path = tmp_path / "topics.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ValueError, match="GroundTruth"):
        load_contract(str(path))
