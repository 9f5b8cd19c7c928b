"""The model from robot_description_topic, the pure parts (ftc_controller.description; issue 17).

The real-process tests (a publisher of the project's URDFs, the controller configured from it)
are tests/test_robot_description_topic.py.
"""

import numpy as np
import pytest

from arm_scenario.model import ArmModel
from arm_scenario.rigid_body import RigidBodyModel
from arm_scenario.urdf import urdf_text
from ftc_controller import schema
from ftc_controller.description import MAX_DESCRIPTION_CHARS, DescriptionSource, model_source, topic_of
from ftc_controller.reports import stats_document
from ftc_controller.settings import settings_from_defaults

TOPIC = "/robot_description"
TWO_LINK = urdf_text(ArmModel(), joints=("joint1", "joint2"))


def _values(**overrides) -> dict:
    values = schema.defaults()
    values.pop("use_sim_time", None)
    values.update(schema.expand_request(values, {"robot_description_topic": TOPIC, **overrides}))
    checked = schema.check(values)
    assert checked.ok, checked.reason
    return values


class _Msg:
    def __init__(self, data):
        self.data = data


def test_the_topic_is_used_only_with_an_empty_robot_description():
    assert topic_of(_values()) == TOPIC
    assert topic_of({**_values(), "robot_description": TWO_LINK}) is None      # the parameter wins
    assert topic_of(schema.defaults()) is None                                # default '': not used
    assert model_source({"robot_description": TWO_LINK}) == "the robot_description parameter"


def test_the_first_usable_urdf_configures_as_the_parameter_would():
    got = []
    src = DescriptionSource(TOPIC, _values(), configure=lambda *a: got.append(a), warn=got.append)
    src.on_message(_Msg(TWO_LINK))
    (settings, model_from, fixed), = got
    assert src.configured and fixed == {"robot_description": TWO_LINK}
    assert model_from == f"{TOPIC} ({len(TWO_LINK)} characters)"
    assert isinstance(settings.law.model, RigidBodyModel) and settings.joints == ("joint1", "joint2")
    # the same model as from the parameter (and, for this URDF, the closed form of Section 4)
    by_param = settings_from_defaults(robot_description=TWO_LINK)
    q = np.array([0.3, -0.7])
    np.testing.assert_allclose(settings.law.model.mass_matrix(q), by_param.law.model.mass_matrix(q), rtol=1e-15)
    np.testing.assert_allclose(settings.law.model.mass_matrix(q), ArmModel().mass_matrix(q), rtol=1e-12)
    assert settings.law.rbf.size == by_param.law.rbf.size == 81


def test_bad_texts_are_refused_naming_the_reason_and_the_source_keeps_waiting():
    warnings, configured = [], []
    src = DescriptionSource(TOPIC, _values(), configure=lambda *a: configured.append(a), warn=warnings.append)
    broken = "<robot name='broken'><link name='base_link'/>"
    for text in ("", "   ", broken, "<robot name='x'><link name='a'/></robot>", None):
        src.on_message(_Msg(text))
    assert not configured and not src.configured and src.counts["refused"] == 5
    assert all(w.startswith(f"robot_description_topic: refused the robot description received on {TOPIC} (")
               for w in warnings)
    assert "empty text (not a URDF)" in warnings[0] and "not valid XML" in warnings[2]
    assert f"{len(broken)} characters, \"{broken}\")" in warnings[2]          # the value, shown
    assert "joints: no joint 'joint1' in the URDF" in warnings[3]
    assert src.last_refusal.startswith("empty text")
    assert "(5 received, 5 refused; last refused: empty text" in src.waiting_text()
    settings, warning = src.offer("<" + " " * MAX_DESCRIPTION_CHARS)
    assert settings is None and f"longer than {MAX_DESCRIPTION_CHARS} characters" in warning
    src.on_message(_Msg(TWO_LINK))                      # a good one after them still configures
    assert src.configured and len(configured) == 1


def test_once_configured_the_model_is_read_only():
    warnings, configured = [], []
    src = DescriptionSource(TOPIC, _values(), configure=lambda *a: configured.append(a), warn=warnings.append)
    src.on_message(_Msg(TWO_LINK))
    src.on_message(_Msg(TWO_LINK))                      # the same again (a late publisher): silent
    assert warnings == [] and len(configured) == 1
    other = urdf_text(ArmModel(m1=3.0), joints=("joint1", "joint2"))
    src.on_message(_Msg(other))
    assert len(configured) == 1 and src.text == TWO_LINK and src.counts["ignored"] == 1
    assert "ignored: the model is fixed once configured" in warnings[0]
    assert src.stats() == {"topic": TOPIC, "configured": True, "characters": len(TWO_LINK), "received": 3,
                           "refused": 0, "ignored": 1, "last_refusal": None}


def test_any_number_of_joints_is_accepted_when_the_model_comes_from_the_topic():
    joints = [f"j{i}" for i in range(7)]
    seven = {"joints": joints, "torque_limit": [50.0] * 7, "tau_limit": [50.0], "reference": ["0.5*sin(t)"],
             "rbf.layout": "per_joint", "rbf.grid": [3, 3], "rbf.lo": [-1.0, -1.5], "rbf.hi": [1.0, 1.5]}
    assert _values(**seven)["joints"] == joints        # the URDF, when it comes, has them
    plain = schema.defaults()
    plain.pop("use_sim_time", None)
    plain.update(schema.expand_request(plain, seven))
    reason = schema.check(plain).reason
    assert reason.startswith("joints: the model.* parameters are the two-link arm") and \
        "robot_description_topic" in reason


@pytest.mark.parametrize("topic", ["/1robot", "robot description", "/a//b", "/a/", "~/x"])
def test_a_topic_that_is_no_topic_name_is_refused_naming_field_and_value(topic):
    values = schema.defaults()
    values.pop("use_sim_time", None)
    values["robot_description_topic"] = topic
    reason = schema.check(values).reason
    assert reason.startswith("robot_description_topic: not a topic name") and repr(topic) in reason


def test_stats_before_configuration_say_so():
    src = DescriptionSource(TOPIC, _values())
    doc = stats_document(None, _values(), 0, None, final=False, description=src)
    assert doc["configured"] is False and "stepped" not in doc
    assert doc["robot_description"]["configured"] is False and doc["law"] == "npftcsc"
