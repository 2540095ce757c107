# 04 — the paper's Fig. 3: two overlapping bars, their union resolved by priority, max, mean and a custom sum.
# Shows: per-attribute conflict resolvers on a scalar (Shore A), an RGBA colour and material fractions; the
# geometry is the same in every row, only the overlap's values change. Run: python examples/04_conflict_rows.py
"""A 5 x 3 grid of cells (mm): rows source / priority / max / mean / custom, columns scalar / colour / fractions.

Each cell is bar A (x in [-10, 4]) and bar B (x in [-4, 10]), 6 mm wide and 3 mm tall, overlapping over 8 mm;
the source row pulls them 2 mm apart. The custom resolver is a Python function traced into the kernel. So that
the whole grid prints on a two-material J750, the colour column's bars also carry bar A's and bar B's fractions
(priority); the printed colour of a colour design comes from example 03's colour workflow.
"""


import wfab as wf

ROWS = ("source", "priority", "max", "mean", "custom")
PITCH_X, PITCH_Y = 26.0, 10.0


def custom_sum(a, b):
    """The custom row: the candidates' sum, capped at 90 A (the J750 Shore model's range ends at 91 A)."""
    return wf.min(a + b, 90.0)


COLUMNS = {  # attribute name -> (value on bar A, value on bar B)
    "shore_hardness": (50.0, 80.0),
    "color_rgba": (wf.vec4(0.9, 0.1, 0.1, 1.0), wf.vec4(0.1, 0.2, 0.9, 1.0)),
    "volume_fractions": (wf.fractions(agilus30=1.0, vero=0.0), wf.fractions(agilus30=0.4, vero=0.6)),
}


def resolver(row: str, name: str):
    """The resolver a row uses for ``name`` (the custom row's colour takes the brighter channel)."""
    if row != "custom":
        return row
    return wf.max if name == "color_rgba" else custom_sum


def cell(row: str, name: str, values) -> wf.Shape:
    """Bars A and B carrying ``name``, united with the row's resolver (placed side by side in the source row)."""
    apart = 2.0 if row == "source" else 0.0
    bar_a = wf.box((14.0, 6.0, 3.0)).translate((-3.0 - apart, 0.0, 0.0)).with_attribute(name, values[0])
    bar_b = wf.box((14.0, 6.0, 3.0)).translate((3.0 + apart, 0.0, 0.0)).with_attribute(name, values[1])
    if name == "color_rgba":
        bar_a = bar_a.with_attribute("volume_fractions", COLUMNS["volume_fractions"][0])
        bar_b = bar_b.with_attribute("volume_fractions", COLUMNS["volume_fractions"][1])
    if row == "source":
        bar_a = bar_a.translate((-4.0, 0.0, 0.0))
        bar_b = bar_b.translate((4.0, 0.0, 0.0))
    if row in ("source", "priority"):
        return wf.union(bar_a, bar_b)
    return wf.union(bar_a, bar_b, resolvers={name: resolver(row, name)})


def grid() -> wf.Shape:
    """Every (row, column) cell at its place in the grid; cells do not touch, so the outer union never conflicts."""
    cells = []
    for i, row in enumerate(ROWS):
        for j, (name, values) in enumerate(COLUMNS.items()):
            cells.append(cell(row, name, values).named(f"{row}/{name}")
                         .translate(((j - 1) * PITCH_X, (2 - i) * PITCH_Y, 0.0)))
    return wf.union(*cells)


design = grid()


def main() -> None:
    """Sample the middle of each overlap and print the resolved value per row and column."""
    for name, (value_a, value_b) in COLUMNS.items():
        print(f"source    {name}: bar A {value_a}, bar B {value_b}")
    for i, row in enumerate(ROWS[1:], start=1):
        points = [((j - 1) * PITCH_X, (2 - i) * PITCH_Y, 0.0) for j in range(len(COLUMNS))]
        result = wf.sample(design, points, attributes=list(COLUMNS))
        values = [result.values[name][j] for j, name in enumerate(COLUMNS)]
        print(f"{row:9s}", "  ".join(f"{name}={value}" for name, value in zip(COLUMNS, values, strict=True)))


if __name__ == "__main__":
    main()
