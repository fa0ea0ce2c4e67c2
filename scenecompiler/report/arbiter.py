"""The report's section on the arbiter's verdict (docs/arbiter.md): a record's ``arbiter`` as HTML."""
from __future__ import annotations

import html
from typing import Any, Mapping, Optional

__all__ = ["arbiter_html"]

#: how many of the arbiter's pixels the table lists (worst first, as the record holds them)
TABLE_ROWS = 16
_CHANNELS = "RGB"


def _num(v: Any, spec: str = ".4g") -> str:
    return format(v, spec) if isinstance(v, (int, float)) else html.escape(str(v))


def arbiter_html(arb: Optional[Mapping[str, Any]]) -> str:
    """The verdict in words, the counts of pixel verdicts and the first pixels with their z-scores; ''
    where the arbiter did not run."""
    if not arb:
        return ""
    counts = ", ".join(f"{html.escape(k)} {v}" for k, v in (arb.get("counts") or {}).items() if v)
    px = list(arb.get("pixels") or [])
    head = (f"<h3>Arbiter</h3><p><b>{html.escape(str(arb.get('words', arb.get('verdict'))))}</b> &mdash; an "
            f"independent float64 Monte Carlo estimate of the {len(px)} most disputed pixels (docs/arbiter.md): "
            f"{counts or 'no pixel'}; a side agrees where |z| &lt; {_num(arb.get('z_agree'), '.3g')} and disagrees "
            f"where |z| &gt; {_num(arb.get('z_crit_render'), '.3g')} (render) / "
            f"{_num(arb.get('z_crit_reference'), '.3g')} (reference); up to {_num(arb.get('samples'), 'd')} samples "
            f"a pixel, {_num(arb.get('seconds'), '.3g')} s.</p>")
    notes = "".join(f"<p>{html.escape(str(n))}</p>" for n in arb.get("notes") or [])
    if not px:
        return head + notes
    cols = ("(x, y)", "channel", "render", "reference", "arbiter", "arbiter s.e.", "z render", "z reference",
            "verdict")
    rows = "".join(
        f"<tr><td>({p['x']}, {p['y']})</td><td>{_CHANNELS[p['channel']] if 0 <= p['channel'] < 3 else p['channel']}"
        f"</td><td>{_num(p['render'])}</td><td>{_num(p['reference'])}</td><td>{_num(p['arbiter'])}</td>"
        f"<td>{_num(p['arbiter_se'], '.2g')}</td><td>{_num(p['z_render'], '.3g')}</td>"
        f"<td>{_num(p['z_reference'], '.3g')}</td><td>{html.escape(str(p['verdict']))}</td></tr>"
        for p in px[:TABLE_ROWS])
    more = f"<p>(the first {TABLE_ROWS} of {len(px)} pixels; every one is in report.json)</p>" \
        if len(px) > TABLE_ROWS else ""
    return (head + notes + "<table><tr>" + "".join(f"<th>{c}</th>" for c in cols) + "</tr>" + rows + "</table>"
            + more)
