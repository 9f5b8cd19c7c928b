"""Studies and benchmarks of the system: not part of the product, not installed.

Run from the repository root (``python -m studies.<name> --help``; each
entry enters the project's ``.venv`` and keeps DDS on this machine like the
scripts do, :mod:`studies._entry`). Nothing under ``ros2_ws/src`` imports
this package (``studies/test/test_layering.py``).

- :mod:`.bench`: the benchmarks of ``scripts/bench.py`` and the harness of
  the system tests (child processes, probe, CPU meter);
- :mod:`.timing_model`: the realtime loop's timing on the offline plant;
- :mod:`.baselines`: the computed-torque PD baseline;
- :mod:`.ablation`, :mod:`.robustness`, :mod:`.robust_ros`,
  :mod:`.timing_study`, :mod:`.replay_timing`, :mod:`.bench_offline`,
  :mod:`.soak`: the research commands (one ``main`` each).

Importing the package puts the repository root on ``PYTHONPATH`` so that the
child processes a study starts (``python -m studies.bench.flood``, ...) find
it from any working directory.
"""

import os
from pathlib import Path

__all__ = ["ROOT"]

#: the repository root (the folder holding ``studies/``)
ROOT = Path(__file__).resolve().parent.parent

_path = os.environ.get("PYTHONPATH", "")
if str(ROOT) not in _path.split(os.pathsep):
    os.environ["PYTHONPATH"] = os.pathsep.join(p for p in (str(ROOT), _path) if p)
