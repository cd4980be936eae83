"""The paper's Chairs and cost claims, each checked on this run's numbers (never asserted)."""

from __future__ import annotations

from .catalog import MODELS, NAMES, PAPER_CHAIRS, PAPER_COST


def common_step(curve: dict[str, dict[int, float]]) -> int | None:
    """The deepest step every network has a validation point at: the equal-budget comparison."""
    shared = set.intersection(*(set(c) for c in curve.values())) if curve else set()
    return max(shared) if shared else None


def cost_claims(rows: dict[str, dict]) -> list[str]:
    """Runtime and size claims against FlowNeXt32: independent of training, so testable now."""
    base = rows.get("flownext32")
    out = []
    for k in ("attflownext32", "midflownext32", "attmidflownext32"):
        if base is None or k not in rows:
            continue
        for what, i, here, there, unit, scale in (
                ("runtime", 0, rows[k]["seconds"], base["seconds"], "ms", 1000),
                ("parameters", 1, rows[k]["params"], base["params"], "M", 1e-6)):
            p_a, p_b = PAPER_COST[k][i], PAPER_COST["flownext32"][i]
            word = "lowers" if p_a < p_b else "raises"
            verdict = "holds" if (here < there) == (p_a < p_b) else "does not hold"
            out.append(f"- {NAMES[k]} {word} {what} vs FlowNeXt32 (paper {p_a:g} vs {p_b:g}"
                       f"{' s' if i == 0 else 'M'}): here {here * scale:.{1 if i else 0}f} vs "
                       f"{there * scale:.{1 if i else 0}f} {unit} -> **{verdict}**")
    return out


def claims(rows: dict[str, dict], col: str, at: dict[str, float] | None = None,
           curve: dict[str, dict[int, float]] | None = None) -> list[str]:
    """The paper's Chairs claims, each checked against this run's numbers (not asserted).

    `curve`: validation EPE by step; each claim compares its two networks at the deepest step both
    have reached (an equal budget per pair, so two networks trained further are compared there).
    `at`: otherwise, each network's EPE at one equal-budget step; without either, the final weights'.
    """
    def epe(k):
        if at is not None and k in MODELS:
            return at.get(k)
        return rows.get(k, {}).get(col)

    out = []
    checks = [
        ("stronger extractor: FlowNeXt32 beats FlowNetS on Chairs", "flownext32", "flownets"),
        ("attention: AttFlowNeXt32 beats FlowNeXt32", "attflownext32", "flownext32"),
        ("midway: MidFlowNeXt32 beats FlowNeXt32", "midflownext32", "flownext32"),
        ("attention + midway: AttMidFlowNeXt32 beats FlowNeXt32", "attmidflownext32", "flownext32"),
        ("attention + midway: AttMidFlowNeXt32 beats MidFlowNeXt32", "attmidflownext32", "midflownext32"),
    ]
    zero = epe("zero")

    for text, a_, b_ in checks:
        shared = set(curve.get(a_, {})) & set(curve.get(b_, {})) if curve else set()
        if shared:
            step = max(shared)
            ea, eb, where = curve[a_][step], curve[b_][step], f" at step {step}"
        else:
            ea, eb, where = epe(a_), epe(b_), ""
        if ea is None or eb is None:
            out.append(f"- {text}: not measured")
            continue
        head = f"- {text} (paper {PAPER_CHAIRS[a_]:.2f} vs {PAPER_CHAIRS[b_]:.2f}): here {ea:.2f} vs {eb:.2f}{where}"
        left = [k for k, e in ((a_, ea), (b_, eb)) if zero is None or e < 0.95 * zero]
        if not left:
            out.append(f"{head} -> **not testable**: both networks are within 5 % of zero flow ({zero:.2f}), i.e. "
                       "still on the initial plateau where they predict little motion")
            continue
        paper = PAPER_CHAIRS[a_] < PAPER_CHAIRS[b_]
        verdict = "holds" if (ea < eb) == paper else "does not hold"
        if len(left) == 1:
            stuck = b_ if left == [a_] else a_
            out.append(f"{head} -> **{verdict} at this budget** only in the sense that {NAMES[left[0]]} left the "
                       f"initial plateau sooner; {NAMES[stuck]} is still within 5 % of zero flow ({zero:.2f}), so the "
                       "converged ranking is untested")
            continue
        out.append(f"{head} -> **{verdict}** at this scale")
    out += cost_claims(rows)
    nets = [k for k in MODELS if epe(k) is not None and k in rows]
    if epe("zero") is not None and nets:
        gains = ", ".join(f"{rows[k]['method'].split(' (')[0]} {100 * (1 - epe(k) / epe('zero')):+.0f} %" for k in nets)
        out.append(f"- learnt beyond predicting no motion (EPE change vs zero flow {epe('zero'):.2f}"
                   f"{' at the step every network has reached' if at is not None else ''}; negative = worse): {gains}")
    classical = [k for k in rows if k not in MODELS and k != "zero" and rows[k].get(col) is not None]
    if nets and classical:
        final = lambda k: rows[k][col]  # noqa: E731 - each method's latest weights, not an equal budget
        best_net = min(nets, key=final)
        best_cl = min(classical, key=final)
        fastest_net = min(nets, key=lambda k: rows[k]["seconds"])
        out.append(f"- deep vs classical accuracy: best network {rows[best_net]['method']} {final(best_net):.2f} "
                   f"(latest weights, {rows[best_net].get('_stamp', '?')} steps), best classical "
                   f"{rows[best_cl]['method']} {final(best_cl):.2f}")
        tv = rows.get("tvl1")
        if tv:
            out.append(f"- deep flow is faster than TV-L1 (the paper's premise): {rows[fastest_net]['method']} "
                       f"{rows[fastest_net]['seconds'] * 1000:.0f} ms vs TV-L1 {tv['seconds'] * 1000:.0f} ms -> "
                       f"**{'holds' if rows[fastest_net]['seconds'] < tv['seconds'] else 'does not hold'}**")
    return out
