"""A failed run says which node failed and why."""

import pytest
import yaml
from hb_experiments.graph_run import RunFailed, run_graph
from hb_bringup.config_files import step_load_files

pytestmark = pytest.mark.graph     # starts node processes over DDS


def test_a_node_refusing_its_parameters_is_named_with_its_reason(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({"valve_driver": {"ros__parameters": {"rolloff_corner": -1.0}}}))
    with pytest.raises(RunFailed) as failure:
        run_graph(tmp_path / "run", [*step_load_files(), bad], 10, plant_parameters={"duration": 0.01}, timeout=60.0)
    text = str(failure.value)
    assert "hb_valve_driver/valve_driver exited with status 2" in text
    assert "rolloff_corner" in text
