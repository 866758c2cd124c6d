"""The formation layer: what makes a network a formation of robots, on top of the
co-simulation core (which knows FMI and networks, not robots).

* ``roles``: the ``[formation]`` annotation (which instances are the reference, the
  leader and the followers), the roles of blocks, and the formation's run hooks: the
  divergence bound on each follower's ``e_L``, the singularity guard counters and the
  summary's metrics, which the core calls without knowing them;
* ``builder``: a leader-follower tree expanded into blocks and wires (the paper's
  wedge, the presets, swapping a controller);
* ``files``: formation files (``[[robots]]``) and the shipped ones (``formations/``);
* ``load``: a network from what a user names on the command line;
* ``metrics``: the metrics of docs/metrics.md.
"""
