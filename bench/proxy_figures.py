"""Quality figures of the garments dressed through a proxy, on every shared garment × pose.

The shared garments have 1.8k–8.4k vertices, below ``redress.bind``'s ``proxy_above``
(20,000): ``bench/figures.py`` never sees the proxy. Here each is subdivided (midpoint, as
``make bench``'s scaling series) past it — ``female_sportsuit01`` three times (110,605
vertices), the others twice (34k–134k) — bound with the defaults (so through a proxy of
about 3,000 vertices), dressed once per shared pose, and scored with
:func:`redress.quality.figures_for_vertices` (exact winding-number inside test, the pose's
self-contact mask; stretch against the subdivided garment). About a minute on 2 cores.

    .venv/bin/python bench/proxy_figures.py
    .venv/bin/python bench/proxy_figures.py --options '{"wrap_relax_iterations": 3}'
    .venv/bin/python bench/proxy_figures.py --filter male_casualsuit01 --json out.json

Reads ``../shared/assets`` (or ``REDRESS_SHARED_ASSETS``); fails with a message without it.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import figures  # noqa: E402
from common import Case, figures_main, load  # noqa: E402
from scaling import subdivide  # noqa: E402

#: Rounds of midpoint subdivision per shared garment.
LEVELS = {"female_sportsuit01": 3, "female_casualsuit01": 2, "male_casualsuit01": 2,
          "male_casualsuit03": 2}


def subdivided(case: Case) -> tuple[np.ndarray, np.ndarray]:
    """The case's garment after its :data:`LEVELS` rounds of midpoint subdivision."""
    return subdivide(*load(case.path("garment")), LEVELS[case.garment])


def run(options: dict, bind_options: dict, name_filter: str = "") -> list[dict]:
    return figures.run(options, bind_options, name_filter, garment_mesh=subdivided)


def main(argv: list[str] | None = None) -> int:
    return figures_main(argv, __doc__, "proxy_figures",
                        ("--filter", "", "only cases whose name contains this"), run,
                        figures.summary)


if __name__ == "__main__":
    raise SystemExit(main())
