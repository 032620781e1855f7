"""msg_docs/ros.md documents every parameter, topic and service of both nodes."""
import pathlib
import re

import pytest

from srms_modal_ros.reports import MARKER_PARAMS, QUERY_PARAMS
from srms_modal_ros.ros_params import markdown_table
from srms_modal_ros.sim_support import SIM_PARAMS

DOC = (pathlib.Path(__file__).parents[2] / "msg_docs" / "ros.md").read_text()


@pytest.mark.parametrize("params", [QUERY_PARAMS + MARKER_PARAMS, SIM_PARAMS], ids=["modal", "sim"])
def test_parameter_tables_are_generated_from_the_definitions(params):
    assert markdown_table(params) in DOC


def _documented(name: str, node: str) -> bool:
    name = name if name.startswith("/") else "/" + name
    rel = name[len(f"/{node}/"):] if name.startswith(f"/{node}/") else None
    candidates = [f"`{name}`"] + ([f"`~/{rel}`"] if rel else []) + [f"`{name.lstrip('/')}`"]
    return any(c in DOC for c in candidates)


def _interfaces(node):
    names = [s.srv_name for s in node.services] + [p.topic_name for p in node.publishers] + \
        [s.topic_name for s in node.subscriptions]
    return [n for n in names if not re.search(r"/(get|set|list|describe)_parameter|/parameter_events|/rosout$"
                                              r"|_parameters_atomically$|get_parameter_types$", n)]


@pytest.mark.parametrize("module, cls, name", [("srms_modal_ros.modal_node", "ModalNode", "srms_modal"),
                                                ("srms_modal_ros.sim_node", "SimNode", "srms_sim")])
def test_node_interfaces_documented(context, module, cls, name):
    import importlib
    node = getattr(importlib.import_module(module), cls)(context=context)
    try:
        missing = [n for n in _interfaces(node) if not _documented(n, name)]
        assert not missing
    finally:
        node.destroy_node()
