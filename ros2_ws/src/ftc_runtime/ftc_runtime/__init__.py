"""What every node and tool shares at run time.

- the parameter engine: each node's parameters are data (a YAML schema beside
  the node), read by one engine that declares, describes, validates and
  documents them;
- the node runner: one ``main`` for every node (signals, executor slices,
  final stats, acknowledgement waits);
- the child-process helper: how the launcher, the benchmarks and the tests
  start and stop nodes.
"""
