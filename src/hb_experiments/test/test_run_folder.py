"""Run folders are unique even for runs started in the same second; ROS_DOMAIN_ID is read or refused by name."""

from __future__ import annotations

from datetime import datetime

import pytest

from hb_experiments.graph_run import explicit_domain
from hb_experiments.run_folder import new_run_folder

NOW = datetime(2026, 12, 23, 16, 12, 5)


def test_runs_in_one_second_get_folders_of_their_own(tmp_path):
    runs = tmp_path / "runs"
    folders = [new_run_folder(runs, now=NOW) for _ in range(3)]
    assert [f.name for f in folders] == ["20261223-161205", "20261223-161205-2", "20261223-161205-3"]
    assert all(f.is_dir() for f in folders)
    replay = [new_run_folder(runs, "-replay", now=NOW) for _ in range(2)]
    assert [f.name for f in replay] == ["20261223-161205-replay", "20261223-161205-2-replay"]


def test_an_existing_file_of_that_name_is_not_taken_either(tmp_path):
    (tmp_path / "20261223-161205").write_text("not a run")
    assert new_run_folder(tmp_path, now=NOW).name == "20261223-161205-2"


@pytest.mark.parametrize("env, domain", [({}, None), ({"ROS_DOMAIN_ID": ""}, None), ({"ROS_DOMAIN_ID": " 7 "}, 7),
                                         ({"ROS_DOMAIN_ID": "0"}, 0), ({"ROS_DOMAIN_ID": "232"}, 232)])
def test_the_domain_set_in_the_environment(env, domain):
    assert explicit_domain(env) == domain


@pytest.mark.parametrize("text", ["233", "-1", "abc", "1.5"])
def test_an_invalid_domain_is_refused_naming_the_variable_and_its_range(text):
    with pytest.raises(ValueError, match=rf"ROS_DOMAIN_ID='{text}': allowed an integer in 0\.\.232, or unset"):
        explicit_domain({"ROS_DOMAIN_ID": text})
