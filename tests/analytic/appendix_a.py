"""Appendix A of the paper, transcribed literally (variable names as printed).

``printed_lengths`` returns l_1..l_12 exactly as printed, with A1, A2, A3 as printed.
Nothing is corrected here; the corrections live in ``corrected_lengths`` and are
documented in docs/errata.md.
"""

from math import cos, sin, sqrt


def _common(q, b):
    q1, q2, q3, q4, q5, q6 = q
    A1 = (b / 2) * (cos(q1) * cos(q3) - sin(q1) * sin(q2) * sin(q3))
    A2 = (b / 2) * (sin(q1) * cos(q3) + cos(q1) * sin(q2) * sin(q3))
    A3 = (b * sqrt(3) / 6) * (1 - cos(q1) * cos(q2))
    return q1, q2, q3, q4, q5, q6, A1, A2, A3


def printed_lengths(q, alpha, delta, l, b):
    q1, q2, q3, q4, q5, q6, A1, A2, A3 = _common(q, b)
    a, d = alpha, delta
    r3 = sqrt(3)
    d30, d60 = 30 * 3.141592653589793 / 180, 60 * 3.141592653589793 / 180
    L = [None] * 13
    L[1] = sqrt(
        (q5 - A2 - (b * r3 / 6) * cos(q1) * cos(q2) - b * r3 / 3 + l * sin(d) * sin(a)) ** 2
        + (q4 - A1 + (b * r3 / 6) * sin(q1) * cos(q2) + l * sin(d) * cos(a)) ** 2
        + (q6 + (b / 2) * cos(q2) * sin(q3) - (b * r3 / 6) * sin(q2) - 2 * l * cos(d)) ** 2
    )
    L[2] = sqrt(
        (q4 - A1 + (b * r3 / 6) * sin(q1) * cos(q2) + l * sin(d) * sin(a - d30) + b / 2) ** 2
        + (q5 - A2 + A3 - l * sin(d) * cos(a - d30)) ** 2
        + (q6 + (b / 2) * cos(q2) * sin(q3) - (b * r3 / 6) * sin(q2) - 2 * l * cos(d)) ** 2
    )
    L[3] = sqrt(
        (q4 - (b * r3 / 3) * sin(q1) * cos(q2) - l * sin(d) * cos(a - d60)) ** 2
        + (q5 - 2 * A3 - l * sin(d) * sin(a - d60)) ** 2
        + (q6 + (b * r3 / 3) * sin(q2) - 2 * l * cos(d)) ** 2
    )
    L[4] = sqrt(
        (q4 - (b * r3 / 3) * sin(q1) * cos(q2) - b / 2 + l * sin(d) * sin(a - d30)) ** 2
        + (q6 + (b * r3 / 3) * sin(q2) - 2 * l * cos(d)) ** 2
        + (q5 + (b * r3 / 6) * cos(q1) * cos(q2) + b * r3 / 6 - l * sin(d) * cos(a - d30)) ** 2
    )
    L[5] = sqrt(
        (q4 + A1 + (b * r3 / 6) * sin(q1) * cos(q2) - l * sin(d) * cos(a - d60) + b / 2) ** 2
        + (q5 + A2 + A3 - l * sin(d) * sin(a - d60)) ** 2
        + (q6 - (b / 2) * cos(q2) * sin(q3) - (b * r3 / 6) * sin(q2) - 2 * l * cos(d)) ** 2
    )
    L[6] = sqrt(
        (q5 + A2 - (b * r3 / 6) * cos(q1) * cos(q2) + l * sin(d) * sin(a) + b * r3 / 6) ** 2
        + (q4 + A1 + (b * r3 / 6) * sin(q1) * cos(q2) + l * sin(d) * cos(a) - b / 2) ** 2
        + (q6 - b / 2 * cos(q2) * sin(q3) - (b * r3 / 6) * sin(q2) - 2 * l * cos(d)) ** 2
    )
    L[7] = sqrt(
        (b / 2 + q4 + A1 + (b * r3 / 6) * sin(q1) * cos(q2) + l * sin(d) * cos(a + d60)) ** 2
        + (A3 + q5 + A2 + l * sin(d) * sin(a + d60)) ** 2
        + (q6 - (b / 2) * cos(q2) * sin(q3) - (b * r3 / 6) * sin(q2) - l * cos(d)) ** 2
    )
    L[8] = sqrt(
        (b * r3 / 3 - q5 + A2 + (b * r3 / 6) * cos(q1) * cos(q2) + l * sin(d) * cos(a + d30)) ** 2
        + (A1 - q4 - (b * r3 / 6) * sin(q1) * cos(q2) - l * sin(d) * sin(a + d30)) ** 2
        + (q6 + (b / 2) * cos(q2) * sin(q3) - (b * r3 / 6) * sin(q2) - l * cos(d)) ** 2
    )
    L[9] = sqrt(
        (b / 2 - q4 + (b * r3 / 3) * sin(q1) * cos(q2) + l * sin(d) * cos(a)) ** 2
        + (b * r3 / 6 + q5 + (b * r3 / 3) * cos(q1) * cos(q2) - l * sin(d) * sin(a)) ** 2
        + (q6 + (b * r3 / 3) * sin(q2) - l * cos(d)) ** 2
    )
    L[10] = sqrt(
        (b / 2 - l * sin(d) * cos(a) + q4 - A1 + (b * r3 / 6) * sin(q1) * cos(q2)) ** 2
        + (A3 - l * sin(d) * sin(a) + q5 - A2) ** 2
        + (q6 + (b / 2) * cos(q2) * sin(q3) - (b * r3 / 6) * sin(q2) - l * cos(d)) ** 2
    )
    L[11] = sqrt(
        (l * sin(d) * cos(a + d60) + q4 - (b * r3 / 3) * sin(q1) * cos(q2)) ** 2
        + (-l * sin(d) * sin(a + d60) - q5 + 2 * A3) ** 2
        + (q6 + (b * r3 / 3) * sin(q2) - l * cos(d)) ** 2
    )
    L[12] = sqrt(
        (b / 2 - l * sin(d) * sin(a + d30) - q4 - A1 - (b * r3 / 6) * sin(q1) * cos(q2)) ** 2
        + (-A3 + l * sin(d) * cos(a + d30) - q5 - A2) ** 2
        + (-q6 + (b / 2) * cos(q2) * sin(q3) + (b * r3 / 6) * sin(q2) + l * cos(d)) ** 2
    )
    return L[1:]


def corrected_lengths(q, alpha, delta, l, b):
    """Appendix A with the one transcription error fixed (docs/errata.md).

    l_4: the Y bracket reads ``q5 + (b√3/6) cos q1 cos q2 + b√3/6 − l sinδ cos(α − 30)``; the
    cabin node A22 sits at ``ρ R e2`` with ρ = b/√3 = b√3/3, so the coefficient of
    ``cos q1 cos q2`` must be ``b√3/3`` (as in l_3, l_9, l_11, which also involve A22/B22).
    """
    L = list(printed_lengths(q, alpha, delta, l, b))
    q1, q2, q3, q4, q5, q6 = q
    r3 = sqrt(3)
    d30 = 30 * 3.141592653589793 / 180
    a, d = alpha, delta
    L[3] = sqrt(
        (q4 - (b * r3 / 3) * sin(q1) * cos(q2) - b / 2 + l * sin(d) * sin(a - d30)) ** 2
        + (q6 + (b * r3 / 3) * sin(q2) - 2 * l * cos(d)) ** 2
        + (q5 + (b * r3 / 3) * cos(q1) * cos(q2) + b * r3 / 6 - l * sin(d) * cos(a - d30)) ** 2
    )
    return L
