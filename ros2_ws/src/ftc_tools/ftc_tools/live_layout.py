"""The Foxglove layout of the live view, for any number of joints (issues 17 and 19).

:func:`foxglove_layout` builds it from the controller's diagnostics layout
(``ftc_msgs_py.layouts.diagnostics_layout``), so the plot paths follow the
offsets of the run's joint count instead of a hand-written 2-joint file:

- one plot per joint: the position ``q_i`` against the reference ``y_d,i``
  and the position bounds (eq. 3);
- the published torques;
- the supervisor's mode (0 waiting, 1 tracking, 2 recovering, 3 holding)
  and the step's flags (``ftc_msgs_py.layouts.FLAGS``);
- the raw ``/joint_states`` and a 3D panel that draws the URDF from
  ``/robot_description``, placed by the frames on ``/tf``.

The file shipped in ``ftc_tools/config/ftc_live_layout.json`` is this
layout for the two-link arm (a test keeps them equal);
``start_system.py --live`` writes the run's own into its folder.

    python -m ftc_tools.live_layout --joints joint1,joint2 --out layout.json
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ftc_msgs_py import names
from ftc_msgs_py.layouts import FLAGS, diagnostics_layout

__all__ = ["foxglove_layout", "write_layout", "main"]

_DIAG = names.TOPIC_DIAGNOSTICS
_TF_TOPIC = "/tf"


def _path(index: int, label: str) -> dict:
    return {"value": f"{_DIAG}.data[{index}]", "enabled": True, "timestampMethod": "receiveTime",
            "label": label}


def _plot(title: str, paths: list[dict]) -> dict:
    return {"title": title, "paths": paths, "showLegend": True, "xAxisVal": "timestamp",
            "followingViewWidth": 10}


def _split(panels: list[str], direction: str):
    """A balanced binary mosaic of ``panels`` (Foxglove's ``layout`` tree)."""
    if len(panels) == 1:
        return panels[0]
    half = (len(panels) + 1) // 2
    return {"direction": direction, "first": _split(panels[:half], direction),
            "second": _split(panels[half:], direction)}


def _arm_panel() -> dict:
    return {
        "cameraState": {"distance": 4.0, "perspective": True, "phi": 60.0, "thetaOffset": 45.0,
                        "target": [0, 0, 0], "targetOffset": [0, 0, 0],
                        "targetOrientation": [0, 0, 0, 1], "fovy": 45, "near": 0.01, "far": 5000},
        "followMode": "follow-none",
        "scene": {"transforms": {"showLabel": True, "axisScale": 0.5}},
        "transforms": {}, "topics": {},
        "layers": {
            "grid": {"visible": True, "frameLocked": True, "label": "Grid", "instanceId": "grid",
                     "layerId": "foxglove.Grid", "size": 4, "divisions": 8, "lineWidth": 1,
                     "color": "#248eff", "position": [0, 0, 0], "rotation": [0, 0, 0], "order": 1},
            "arm": {"visible": True, "frameLocked": True,
                    "label": f"arm ({names.TOPIC_ROBOT_DESCRIPTION}, frames on {_TF_TOPIC})",
                    "instanceId": "arm", "layerId": "foxglove.Urdf", "sourceType": "topic",
                    "topic": names.TOPIC_ROBOT_DESCRIPTION, "framePrefix": "", "displayMode": "auto",
                    "order": 2},
        },
    }


def foxglove_layout(joints) -> dict:
    """The live view's Foxglove layout for ``joints`` (names, in the diagnostics' order)."""
    joints = [str(j) for j in joints]
    if not joints:
        raise ValueError("joints: at least one joint name is needed, got []")
    layout = diagnostics_layout(len(joints))
    at = {name: layout.offsets[name][0] for name, _ in layout.blocks}
    panels: dict[str, dict] = {}
    for i, joint in enumerate(joints):
        panels[f"Plot!pos{i + 1}"] = _plot(
            f"{joint}: position vs reference and bounds [rad]",
            [_path(at["q"] + i, f"q{i + 1}"), _path(at["yd"] + i, f"yd{i + 1}"),
             _path(at["pos_lo"] + i, "lower bound"), _path(at["pos_hi"] + i, "upper bound")])
    panels["Plot!tau"] = _plot("torques published [N m]",
                               [_path(at["tau"] + i, f"tau{i + 1}") for i in range(len(joints))])
    flags = ", ".join(f"{bit} {name.replace('_', ' ')}" for name, bit in FLAGS.items())
    panels["Plot!mode"] = _plot(
        f"supervisor mode (0 waiting, 1 tracking, 2 recovering, 3 holding); flags ({flags})",
        [_path(at["mode"], "mode"), _path(at["flags"], "flags")])
    panels["RawMessages!state"] = {"topicPath": names.TOPIC_JOINT_STATES, "diffEnabled": False}
    panels["3D!arm"] = _arm_panel()
    positions = [f"Plot!pos{i + 1}" for i in range(len(joints))]
    tree = {"direction": "row", "first": _split(positions, "column"),
            "second": {"direction": "column", "first": "3D!arm",
                       "second": {"direction": "column", "first": "Plot!tau",
                                  "second": {"direction": "row", "first": "Plot!mode",
                                             "second": "RawMessages!state"}},
                       "splitPercentage": 45},
            "splitPercentage": 50}
    return {"configById": panels, "globalVariables": {}, "userNodes": {},
            "playbackConfig": {"speed": 1}, "layout": tree}


def write_layout(path, joints) -> Path:
    """Write :func:`foxglove_layout` of ``joints`` to ``path`` (JSON); the path."""
    path = Path(path)
    path.write_text(json.dumps(foxglove_layout(joints), indent=2) + "\n", encoding="utf-8")
    return path


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m ftc_tools.live_layout",
                                description="Write the live view's Foxglove layout for some joints.")
    p.add_argument("--joints", default=",".join(names.JOINTS),
                   help="comma-separated joint names, in the controller's order "
                        f"(default {','.join(names.JOINTS)})")
    p.add_argument("--out", required=True, help="the layout file to write (JSON)")
    args = p.parse_args(sys.argv[1:] if argv is None else argv)
    joints = [j.strip() for j in args.joints.split(",") if j.strip()]
    try:
        print(write_layout(args.out, joints))
    except ValueError as exc:
        print(f"live_layout: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
