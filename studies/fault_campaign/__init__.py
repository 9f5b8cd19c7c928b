"""The fault campaign of issue 15: faults injected into the running system, and the offline batches.

``python scripts/fault_campaign.py`` (not in CI; :mod:`.cli`). Modules:

- :mod:`.faults`: the faults (controller stalls, a simulator stop, a foreign ``/joint_states``
  publisher, a burst of 50 states not received, a live retune) and how each is injected;
- :mod:`.realtime`: one run through ROS (real processes, a probe node) with one fault;
- :mod:`.judge`: a run judged from the simulator's states on the simulator's clock;
- :mod:`.offline`: batched supervised runs on the model plant (random starts inside and
  outside the bounds, outages), through ``core.supervised.simulate_supervised``;
- :mod:`.report`: the tables (markdown, JSON) and the figure of one recovery.
"""

__all__: list[str] = []
