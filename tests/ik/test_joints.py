"""The joint table: names, order, limits and groups."""

from __future__ import annotations

import pytest

from bridge.ik import FINGERS, JOINT_GROUPS, JOINT_NAMES, JOINTS
from bridge.ik.joints import joint_index


def test_21_unique_names_thumb_first():
    assert len(JOINT_NAMES) == 21 == len(set(JOINT_NAMES))
    assert JOINT_NAMES[:5] == ("thumb_cmc_flexion", "thumb_cmc_abduction", "thumb_mcp_flexion",
                               "thumb_mcp_abduction", "thumb_ip_flexion")
    for f in FINGERS:
        assert [n for n in JOINT_NAMES if n.startswith(f)] == [
            f"{f}_mcp_abduction", f"{f}_mcp_flexion", f"{f}_pip_flexion", f"{f}_dip_flexion"]


def test_limits_are_ordered_and_sourced():
    for j in JOINTS:
        assert j.lower_rad < 0 < j.upper_rad, j  # the flat hand is inside every range
        assert j.source


def test_groups_partition_the_joints():
    members = sorted(i for g in JOINT_GROUPS.values() for i in g)
    assert members == list(range(21))


def test_joint_index_lists_valid_names():
    assert joint_index("ring_pip_flexion") == JOINT_NAMES.index("ring_pip_flexion")
    with pytest.raises(KeyError, match="thumb_cmc_flexion"):
        joint_index("elbow")
