"""A network from what a user names on the command line: a preset, a formation file,
a ``.toml`` network or an ``.ssp`` archive, with an optional controller for every
follower (used by ``run``, ``export-ssp``, ``info``, ``validate`` and studies)."""
from __future__ import annotations

import re
import sys
from pathlib import Path
from typing import Optional

from ..errors import NetworkError

__all__ = ["load_network"]


def load_network(arg: str, controller: Optional[str] = None):
    """A preset, a formation file, a ``.toml`` network or an ``.ssp`` archive; with
    ``controller`` (a key such as ``sbsmc`` or any block reference) for every follower."""
    # imported here, not at the top: the CLI imports this module at its start-up, and
    # these load the blocks, the controllers and the plants
    from blocks import BlockError, registry
    from ..networks.network import load_toml, read_toml
    from ..networks.ssp import load_ssp
    from .builder import CONTROLLERS, swap
    from .files import PRESET_FILES as PRESETS, load_formation, load_preset
    from .roles import formation_of
    ref = None
    if controller:
        try:
            ref = registry.controller_ref(controller)
        except BlockError as exc:
            raise NetworkError(f"--controller: {exc}") from None
    key = {v: k for k, v in CONTROLLERS.items()}.get(ref)    # a built-in controller
    path = Path(arg)
    formation = False                       # a formation file (it has [[robots]])
    if arg in PRESETS:
        net = load_preset(arg, key)
    elif path.suffix.lower() == ".toml":
        data = read_toml(path)              # once: a 100,000-robot file takes seconds
        formation = "robots" in data
        net = (load_formation(path, key and CONTROLLERS[key], data=data) if formation
               else load_toml(path, data))
    elif path.suffix.lower() == ".ssp":
        net = load_ssp(path)
    else:
        raise NetworkError(f"{arg!r}: not a preset ({', '.join(PRESETS)}), a .toml network "
                           "file nor an .ssp archive")
    if ref is not None and (key is None or not (arg in PRESETS or formation)):
        form = formation_of(net)
        if form is None:
            raise NetworkError(f"{arg}: --controller needs a [formation] table naming the "
                               "followers")
        for f in form.followers:
            print(swap(net, f"{f}_ctrl", ref).line(), file=sys.stderr)
        if arg in PRESETS:
            stem = re.sub(r"[^A-Za-z0-9_.-]+", "_", ref.rsplit(":", 1)[-1]).lower()
            net.name = f"{arg}-{stem}"
    return net
