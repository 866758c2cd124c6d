"""A network from what a user names on the command line: a preset, a formation file,
a ``.toml`` network, an SSP system (an ``.ssp`` archive, a bare ``.ssd``, a folder
holding ``SystemStructure.ssd``), an OSP system structure (``OspSystemStructure.xml``
or its folder) or one ``.fmu`` (a network of one), with an optional controller for every
follower (used by ``run``, ``export-ssp``, ``info``, ``validate`` and studies)."""
from __future__ import annotations

import re
import sys
from pathlib import Path
from typing import Optional

from ..errors import NetworkError

__all__ = ["load_network"]


def load_network(arg: str, controller: Optional[str] = None, *,
                 stop: Optional[float] = None, step: Optional[float] = None,
                 input_file: Optional[Path] = None):
    """A preset, a formation file, a ``.toml`` network, an SSP system or one FMU; with
    ``controller`` (a key such as ``sbsmc`` or any block reference) for every follower.
    ``stop`` and ``step`` are the user's, where the file has none (an FMU's default
    step depends on the stop: ``networks.single_fmu.default_experiment``);
    ``input_file``: fmpy's input file of one FMU."""
    # imported here, not at the top: the CLI imports this module at its start-up, and
    # these load the blocks, the controllers and the plants
    from blocks import BlockError, registry
    from blocks.names import did_you_mean
    from ..networks.network import load_toml, read_toml
    from ..networks.osp import OSP_FILE, is_osp, load_osp
    from ..networks.single_fmu import fmu_network, is_fmu
    from ..networks.ssp import SSD_NAME, load_system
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
    elif path.suffix.lower() in (".ssp", ".ssd") or (path / SSD_NAME).is_file():
        net = load_system(path, step=step)
    elif is_osp(path):
        net = load_osp(path, stop=stop, step=step)
    elif path.is_dir():
        raise NetworkError(f"{arg}: a folder holding neither {SSD_NAME} (an unpacked SSP) "
                           f"nor {OSP_FILE} (an OSP system structure)")
    elif is_fmu(arg):
        net = fmu_network(path, stop=stop, step=step, input_file=input_file)
    else:
        raise NetworkError(f"{arg!r}: not a preset ({', '.join(PRESETS)}), a .toml network "
                           f"file, an .ssp archive, an .ssd, a folder holding {SSD_NAME}, "
                           f"an {OSP_FILE} nor an .fmu{did_you_mean(arg, PRESETS)}")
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
