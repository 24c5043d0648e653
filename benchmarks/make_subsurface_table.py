"""Write src/hertzfix/contact/data/subsurface_table.json: the sub-surface stress factors c(b/a, ν).

For every b/a of ``hertzfix.contact.subsurface.TABLE_RATIOS`` and ν of ``TABLE_NUS``, and for Tresca
and von Mises, the largest principal shear τ1/p0 (or σ_vM/p0) on the axis under the elliptical
Hertz pressure and the depth of the maximum in units of the minor semi-axis b, by quadrature of
the Boussinesq field (docs/theory.md §6b). b/a = 0 is the line contact, b/a = 1 the circular
closed form. Takes about a minute.

Run: python benchmarks/make_subsurface_table.py
"""

import json
import time
from pathlib import Path

from hertzfix.contact.subsurface import make_table

OUT = Path(__file__).resolve().parents[1] / "src" / "hertzfix" / "data" / "subsurface_table.json"


def main():
    t0 = time.perf_counter()
    table = make_table()
    OUT.write_text(json.dumps(table, indent=1) + "\n")
    print(f"wrote {OUT} ({len(table['ratios'])} b/a x {len(table['nus'])} nu) in "
          f"{time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()
