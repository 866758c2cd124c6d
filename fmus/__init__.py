"""Thin pythonfmu slaves over the plain-Python blocks.

``fmus.adapter`` is the one slave of a block, whatever the FMI version;
``fmus.base.BlockSlave`` exposes it through FMI 2.0 co-simulation (pythonfmu) and
``fmus.base3.BlockSlave3`` through FMI 3.0 (pythonfmu3). ``fmus.build``
generates one slave per block named in ``blocks.registry`` (built-in or user block) and
packs it with the ``blocks``, ``plant`` and ``controllers`` packages into a standalone
FMU that needs only a Python runtime in the host. Nothing in this package but the
builder imports numpy, fmpy or the orchestrator.
"""
__version__ = "0.1.0"
