"""Numbers as MJCF text, for the writers of the committed, commented files (model and scene)."""


def num(x: float) -> str:
    """A number as MJCF text: 12 significant digits (well below every tolerance that reads it)."""
    s = f"{float(x):.12g}"
    return "0" if s in ("-0", "0") else s


def nums(xs) -> str:
    """Numbers as a space-separated MJCF list."""
    return " ".join(num(x) for x in xs)
