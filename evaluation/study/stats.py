"""Statistics of the "real or synthesised?" test, on plain rows (no Django here).

A response is 1 when the participant judged the clip real, 0 when synthesised. The realism score of a
clip, a sentence or a condition is the mean of its responses; its 95% interval is Wilson's score
interval. Conditions are compared two ways: pooled responses by Fisher's exact test on the 2x2 table,
and per-participant proportions by the Wilcoxon signed-rank test (paired: the same participants saw
both conditions); each family of pairwise p-values is corrected with Holm's step-down method. Per
participant, telling the real condition from each synthetic one is summarised by signal detection:
d' = z(H) - z(F) and criterion c = -(z(H) + z(F)) / 2, with H = P("real" | real clip) and
F = P("real" | synthetic clip), both with the log-linear correction (k + 0.5) / (n + 1) (Hautus 1995)
so that rates of 0 or 1 stay finite.
"""
from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass
from itertools import combinations
from statistics import NormalDist

Z95 = NormalDist().inv_cdf(0.975)  # 1.959964...


@dataclass(frozen=True)
class Response:
    participant: str
    sentence: str
    condition: str
    real: int  # 1 = judged real


@dataclass(frozen=True)
class Rate:
    n: int
    k: int  # responses "real"
    mean: float
    low: float  # 95% Wilson interval
    high: float


def wilson_interval(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a proportion k/n; (0, 1) when n = 0."""
    if n == 0:
        return 0.0, 1.0
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return max(0.0, centre - half), min(1.0, centre + half)


def rate(values: list[int]) -> Rate:
    n, k = len(values), sum(values)
    low, high = wilson_interval(k, n)
    return Rate(n, k, k / n if n else float("nan"), low, high)


def per_sentence(responses: list[Response]) -> dict[tuple[str, str], Rate]:
    groups: dict[tuple[str, str], list[int]] = defaultdict(list)
    for r in responses:
        groups[(r.sentence, r.condition)].append(r.real)
    return {key: rate(values) for key, values in groups.items()}


def per_condition(responses: list[Response]) -> dict[str, Rate]:
    groups: dict[str, list[int]] = defaultdict(list)
    for r in responses:
        groups[r.condition].append(r.real)
    return {key: rate(values) for key, values in groups.items()}


def holm(p_values: list[float]) -> list[float]:
    """Holm-Bonferroni adjusted p-values, in the input's order."""
    m = len(p_values)
    order = sorted(range(m), key=lambda i: p_values[i])
    adjusted, running = [0.0] * m, 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * p_values[i]))
        adjusted[i] = running
    return adjusted


@dataclass(frozen=True)
class Comparison:
    a: str
    b: str
    test: str
    statistic: float
    p: float
    p_holm: float
    n: int  # responses (pooled) or participants (paired)


def pairwise(responses: list[Response], conditions: list[str]) -> list[Comparison]:
    """Every pair of conditions, pooled (Fisher) and paired per participant (Wilcoxon), Holm-corrected."""
    from scipy import stats as sps

    rates = per_condition(responses)
    props = participant_proportions(responses)
    pooled, paired = [], []
    for a, b in combinations(conditions, 2):
        ra, rb = rates.get(a, Rate(0, 0, 0, 0, 1)), rates.get(b, Rate(0, 0, 0, 0, 1))
        table = [[ra.k, ra.n - ra.k], [rb.k, rb.n - rb.k]]
        odds, p = sps.fisher_exact(table) if ra.n and rb.n else (float("nan"), 1.0)
        pooled.append((a, b, float(odds), float(p), ra.n + rb.n))
        pairs = [(v[a], v[b]) for v in props.values() if a in v and b in v]
        diffs = [x - y for x, y in pairs]
        if any(d != 0 for d in diffs):
            w = sps.wilcoxon([x for x, _ in pairs], [y for _, y in pairs], zero_method="wilcox")
            paired.append((a, b, float(w.statistic), float(w.pvalue), len(pairs)))
        else:
            paired.append((a, b, 0.0, 1.0, len(pairs)))
    out = []
    for family, test in ((pooled, "fisher_exact (odds ratio)"), (paired, "wilcoxon_signed_rank (W)")):
        for (a, b, stat, p, n), p_adj in zip(family, holm([f[3] for f in family])):
            out.append(Comparison(a, b, test, stat, p, p_adj, n))
    return out


def participant_proportions(responses: list[Response]) -> dict[str, dict[str, float]]:
    """participant -> condition -> proportion judged real."""
    groups: dict[str, dict[str, list[int]]] = defaultdict(lambda: defaultdict(list))
    for r in responses:
        groups[r.participant][r.condition].append(r.real)
    return {p: {c: sum(v) / len(v) for c, v in conds.items()} for p, conds in groups.items()}


@dataclass(frozen=True)
class Detection:
    participant: str
    synthetic: str
    hit_rate: float  # corrected P("real" | real clip)
    false_alarm_rate: float  # corrected P("real" | synthetic clip)
    d_prime: float
    criterion: float


def detection(responses: list[Response], *, real_condition: str, conditions: list[str]) -> list[Detection]:
    counts: dict[tuple[str, str], list[int]] = defaultdict(lambda: [0, 0])  # (participant, cond) -> [k, n]
    for r in responses:
        c = counts[(r.participant, r.condition)]
        c[0] += r.real
        c[1] += 1
    z = NormalDist().inv_cdf
    out = []
    for participant in sorted({r.participant for r in responses}):
        hk, hn = counts.get((participant, real_condition), [0, 0])
        for synthetic in conditions:
            if synthetic == real_condition:
                continue
            fk, fn = counts.get((participant, synthetic), [0, 0])
            if hn == 0 or fn == 0:
                continue
            h, f = (hk + 0.5) / (hn + 1), (fk + 0.5) / (fn + 1)
            out.append(Detection(participant, synthetic, h, f, z(h) - z(f), -(z(h) + z(f)) / 2))
    return out
