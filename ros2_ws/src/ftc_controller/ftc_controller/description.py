"""The model from a robot-description topic (issue 17): wait, configure once, refuse a bad URDF.

ROS-free; the node (:mod:`ftc_controller.node`) only moves the messages. With the
``robot_description`` parameter empty and ``robot_description_topic`` set (e.g.
``/robot_description``, where ``arm_sim`` publishes the URDF it loaded, as
robot_state_publisher does: ``std_msgs/String``, reliable, transient local, depth 1,
``ftc_msgs_py.qos.robot_description_profile``), the controller starts *unconfigured*:

- it does not engage: it has no ``/joint_states`` subscription yet (so a simulator that
  waits for its controller, ``arm_sim``'s start rule, holds its first state), sends no
  command, says why at start and every 5 s (:meth:`DescriptionSource.waiting_text`), and
  refuses parameter requests with the same reason;
- the first URDF text that gives a model configures it, by the path the parameter uses
  (:func:`ftc_controller.settings.build_settings` with that text as ``robot_description``:
  pinocchio's :class:`~arm_scenario.rigid_body.RigidBodyModel`, joints matched to the
  ``joints`` parameter by name, ``model.g`` its gravity);
- a text that gives no model (not a URDF, a joint of ``joints`` missing, a singular
  ``M(0)``, more than :data:`MAX_DESCRIPTION_CHARS`) is refused with the reason; the
  controller keeps waiting for the next one and never fails on it;
- once configured the model is read-only: the same text again is ignored silently, a
  different one with a warning (restart the controller to take another arm).

The ``robot_description`` parameter keeps its value (``''``); the text the model came from
is :attr:`DescriptionSource.text`, and the stats say where it came from (:meth:`stats`).
"""

from __future__ import annotations

from .settings import Settings, build_settings

__all__ = ["DescriptionSource", "topic_of", "model_source", "MAX_DESCRIPTION_CHARS"]

MAX_DESCRIPTION_CHARS = 8 << 20
"""Longest URDF text taken (8 Mi characters; pybullet_data's ``kuka_iiwa/model.urdf`` has about
10 k: meshes are files it names, not text in it)."""


def topic_of(values: dict) -> str | None:
    """The topic the model is to come from: ``robot_description_topic`` when ``robot_description``
    is empty (the parameter wins when both are given), else ``None``."""
    topic = values.get("robot_description_topic") or ""
    return topic if topic and not values.get("robot_description") else None


def model_source(values: dict) -> str:
    """Where the model of a controller configured from its parameters comes from (the ready line)."""
    return "the robot_description parameter" if values.get("robot_description") else \
        "the model.* parameters (two-link arm)"


def _head(text: str) -> str:
    """The start of a text for a message (one line, at most 60 characters)."""
    one = " ".join(text.split())
    return repr(one if len(one) <= 60 else one[:57] + "...")


class DescriptionSource:
    """Configuration from the texts received on ``topic`` (module doc).

    ``values``: the controller's accepted parameter values (``robot_description`` empty);
    ``signals``: the ``TimeSignals`` built from them (built again when ``None``);
    ``configure(settings, model_from, fixed)``: called once, by :meth:`on_message`, with the
    settings of the first usable text, where they came from (for the ready line) and the
    values fixed under every later request (``{"robot_description": text}``); ``warn(text)``:
    where the refusals go.
    """

    def __init__(self, topic: str, values: dict, signals=None, *, configure=None, warn=None):
        self.topic = topic
        self._values = dict(values)
        self._signals = signals
        self._configure = configure
        self._warn = warn
        self.text: str | None = None          # the URDF the model came from, once configured
        self.counts = {"received": 0, "refused": 0, "ignored": 0}
        self.last_refusal: str | None = None

    @property
    def configured(self) -> bool:
        return self.text is not None

    def on_message(self, msg) -> None:
        """The subscription's callback (a ``std_msgs/String``): :meth:`offer` its ``data``, say the
        warning, configure the controller with the first usable one."""
        settings, warning = self.offer(getattr(msg, "data", None))
        if warning and self._warn is not None:
            self._warn(warning)
        if settings is not None and self._configure is not None:
            self._configure(settings, f"{self.topic} ({len(self.text)} characters)",
                            {"robot_description": self.text})

    def offer(self, text) -> tuple[Settings | None, str | None]:
        """One received text: ``(settings, None)`` for the first that gives a model; ``(None,
        warning)`` for a refused one, or a different one once configured; ``(None, None)`` for
        the configured text again."""
        self.counts["received"] += 1
        if self.configured:
            if text == self.text:
                return None, None
            self.counts["ignored"] += 1
            text = text if isinstance(text, str) else ""
            return None, (f"robot_description_topic: a different robot description on {self.topic} "
                          f"({len(text)} characters, {_head(text)}) ignored: the model is fixed once "
                          "configured (read-only while running; restart the controller for another arm)")
        if not isinstance(text, str) or not text.strip():
            return None, self._refuse(text if isinstance(text, str) else "", "empty text (not a URDF)")
        if len(text) > MAX_DESCRIPTION_CHARS:
            return None, self._refuse(text, f"longer than {MAX_DESCRIPTION_CHARS} characters")
        try:
            settings = build_settings({**self._values, "robot_description": text}, signals=self._signals)
        except Exception as exc:  # noqa: BLE001 - text from the wire: any failure is a refusal
            return None, self._refuse(text, str(exc) or type(exc).__name__)
        self.text = text
        return settings, None

    def _refuse(self, text: str, reason: str) -> str:
        self.counts["refused"] += 1
        self.last_refusal = reason
        return (f"robot_description_topic: refused the robot description received on {self.topic} "
                f"({len(text)} characters, {_head(text)}): {reason}; still not configured, waiting "
                "for another (no command until one gives the model)")

    def waiting_text(self) -> str:
        """Why the controller does not engage yet (the throttled warning, the refusal of a request)."""
        last = f"; last refused: {self.last_refusal}" if self.last_refusal else ""
        return (f"not configured: no usable robot description received on {self.topic} yet "
                f"(robot_description is '', robot_description_topic {self.topic}): not subscribed to "
                f"/joint_states, no command ({self.counts['received']} received, "
                f"{self.counts['refused']} refused{last})")

    def stats(self) -> dict:
        """For the stats document: the topic, whether configured, the counters, the last refusal."""
        return {"topic": self.topic, "configured": self.configured,
                "characters": None if self.text is None else len(self.text), **self.counts,
                "last_refusal": self.last_refusal}
