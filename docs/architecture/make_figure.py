"""Draw docs/architecture/layers.png: the packages as layers, each importing only those
below it (the contracts of pyproject.toml's [tool.importlinter]).

    python docs/architecture/make_figure.py
"""
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import FancyBboxPatch  # noqa: E402

OUT = Path(__file__).resolve().parent / "layers.png"

CORE = "#dbe9f6"
FORMATION = "#fde2c8"
MATH = "#dcefd9"
TOP = "#eeeeee"

# (row, x, width, label, detail, colour); row 0 is the top
BOXES = [
    (0, 0.0, 10.0, "orchestrator.cli",
     "one sub-command per task; parses the options into RunOptions", TOP),
    (1, 0.0, 4.9, "orchestrator.studies", "many runs: grids, samples, tables", TOP),
    (1, 5.1, 4.9, "orchestrator.analysis", "paper, compare, plots, animate", TOP),
    (2, 0.0, 10.0, "orchestrator.formation",
     "roles ([formation], the run hooks), builder, files, load, metrics", FORMATION),
    (3, 0.0, 10.0, "orchestrator.networks.ssp", "SSP 1.0 archives, checked as run checks them",
     CORE),
    (4, 0.0, 10.0, "orchestrator.running",
     "schedule, stepping, master + observers, recorder, job, store, signals", CORE),
    (5, 0.0, 10.0, "orchestrator.networks.network",
     "blocks, wires, experiment, annotations (TOML)", CORE),
    (6, 0.0, 10.0, "orchestrator.fmi", "FMUs: archive, check, model, units (FMI 2.0, 3.0, "
     "in-process, isolated)", CORE),
    (7, 0.0, 10.0, "orchestrator.files | errors | exit | progress", "atomic writes, the errors",
     CORE),
    (8.4, 0.0, 3.2, "fmus", "thin pythonfmu slaves; the builder", MATH),
    (8.4, 3.4, 3.2, "controllers", "the laws, plain Python", MATH),
    (9.4, 3.4, 3.2, "plant", "the robots' models", MATH),
    (10.4, 0.0, 10.0, "blocks", "the block protocol and registry ('module:Class' data)", MATH),
]


def main() -> Path:
    fig, ax = plt.subplots(figsize=(10, 9.2))
    h = 0.8
    for row, x, w, label, detail, colour in BOXES:
        y = -row
        ax.add_patch(FancyBboxPatch((x, y - h), w, h, boxstyle="round,pad=0.02,rounding_size=0.1",
                                    fc=colour, ec="#555555", lw=1.0))
        ax.text(x + 0.15, y - 0.3, label, fontsize=10.5, weight="bold", va="center")
        ax.text(x + 0.15, y - 0.6, detail, fontsize=8.2, va="center", color="#333333")
    ax.annotate("", xy=(10.45, -7.8), xytext=(10.45, -0.05),
                arrowprops=dict(arrowstyle="->", color="#555555", lw=1.2))
    ax.text(10.6, -3.9, "imports only downwards", rotation=90, va="center", fontsize=9,
            color="#555555")
    ax.text(7.0, -9.0, "the math imports nothing of\nfmus or the orchestrator",
            fontsize=8.5, color="#2d6a2d")
    handles = [plt.Rectangle((0, 0), 1, 1, fc=c, ec="#555555") for c in (CORE, FORMATION, MATH)]
    ax.legend(handles, ["co-simulation core: knows FMI and networks, no robots",
                        "formation layer: plugs into the core as an annotation",
                        "the math: blocks, plants, controllers"],
              loc="lower center", bbox_to_anchor=(0.5, -0.08), ncol=1, fontsize=8.5,
              frameon=False)
    ax.set_xlim(-0.2, 11.2)
    ax.set_ylim(-11.4, 0.2)
    ax.axis("off")
    fig.tight_layout()
    fig.savefig(OUT, dpi=110)
    plt.close(fig)
    return OUT


if __name__ == "__main__":
    print(main())
