"""index.html of an aggregate: the summary table, the paper's claims checked, the figures, what
was skipped, and, for small cells, what such cells can and cannot show."""
from __future__ import annotations

import html
import math
from pathlib import Path

from .claims import REDUCED_STUDY


def _cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return "" if math.isnan(v) else f"{v:.4g}"
    return html.escape(str(v))


def _mean_cell(r, q) -> str:
    m = _cell(r.get(f"{q}_mean"))
    if not m:
        return ""
    ci, se, neff = _cell(r.get(f"{q}_ci95")), _cell(r.get(f"{q}_sem")), _cell(r.get(f"{q}_neff"))
    if r.get(f"{q}_short"):
        return f"{m} ± {se} <i>short</i>" if se else f"{m} <i>short</i>"
    txt = f"{m} ± {ci}" if ci else (f"{m} ± {se} (s.e.)" if se else m)
    return txt + (f" <small>n<sub>eff</sub>={neff}</small>" if neff else "")


def _caveat(rep) -> list[str]:
    """The small-cell paragraph, with the link to the reduced study."""
    if not rep.cell_note:
        return []
    return [f"<p class='caveat'>{html.escape(rep.cell_note)} See the reduced study: "
            f"<a href='{html.escape(rep.reduced_study)}'>{html.escape(REDUCED_STUDY.as_posix())}</a>.</p>"]


def _claims(results) -> list[str]:
    """The paper's claims (campaign/claims.py) with their verdicts and evidence."""
    if not results:
        return []
    parts = ["<h2>The paper's claims, checked</h2><p>A comparison decides only where its difference "
             "clears the combined 95 % intervals; <i>not resolved</i>: some do not (or a series is too "
             "short); <i>no data</i>: the campaign lacks the cases. Also in "
             "<a href='claims.csv'>claims.csv</a>, <a href='claims.md'>claims.md</a>.</p>",
             "<table><tr><th class='l'>claim</th><th class='l'>paper</th><th class='l'>verdict</th>"
             "<th class='l'>evidence</th></tr>"]
    for r in results:
        parts.append(f"<tr><td class='l'>{html.escape(r.statement)}</td><td class='l'>"
                     f"{html.escape(r.section)}</td><td class='l {r.verdict.replace(' ', '-')}'>"
                     f"{html.escape(r.verdict)}</td><td class='l'><small>{html.escape(r.evidence)}"
                     f"</small></td></tr>")
    parts.append("</table>")
    return parts


def write_index(path: Path, campaign: str, rep, cols: list[str], quantities: tuple) -> None:
    """The page for aggregate's report ``rep``: ``quantities`` are its measured quantities (their
    means in the table), passed in because the aggregate imports this module, not the reverse."""
    shown = ["id", "label", "phi_nominal", "phi_realised", "Re_p", "density_ratio", "Ba", "shape"]
    shown = [c for c in shown if c in cols]
    parts = [
        "<!doctype html><html><head><meta charset='utf-8'>",
        f"<title>{html.escape(campaign)}: results</title>",
        "<style>body{font-family:sans-serif;margin:1.5em}table{border-collapse:collapse;"
        "font-size:12px}td,th{border:1px solid #ccc;padding:2px 6px;text-align:right}"
        "td.l,th.l{text-align:left}figure{display:inline-block;margin:8px;vertical-align:top}"
        "img{max-width:560px}figcaption{font-size:12px}p.caveat{background:#fff4d6;"
        "border-left:4px solid #e0a000;padding:6px 10px;max-width:60em}"
        "td.holds{background:#dff0d8}td.fails{background:#f2dede}</style></head><body>",
        f"<h1>Campaign {html.escape(campaign)}</h1>",
        f"<p>{len(rep.rows)} finished job(s); steady-state means ± 95 % intervals from each series' "
        f"own correlation time, with the effective sample count n<sub>eff</sub>; <i>short</i>: the "
        f"series is too short for its correlation time (± its standard deviation; no interval). "
        f"Data: <a href='summary.csv'>summary.csv</a>, <a href='summary.h5'>summary.h5</a>.</p>",
    ]
    parts += _caveat(rep)
    parts.append("<h2>Summary</h2><table><tr>")
    for c in shown:
        parts.append(f"<th class='l'>{html.escape(c)}</th>")
    for q in quantities:
        parts.append(f"<th>{html.escape(q)}</th>")
    parts.append("<th class='l'>wall = bulk μr within 95 %?</th></tr>")
    for r in rep.rows:
        parts.append("<tr>")
        for c in shown:
            parts.append(f"<td class='l'>{_cell(r.get(c))}</td>")
        for q in quantities:
            parts.append(f"<td>{_mean_cell(r, q)}</td>")
        parts.append(f"<td class='l'>{_cell(r.get('mu_r_wall_bulk_agree'))}</td></tr>")
    parts.append("</table>")
    parts += _claims(rep.claims)
    if rep.skipped:
        parts.append(f"<h2>Skipped ({len(rep.skipped)} unfinished)</h2><ul>")
        for jid, label, state, reason in rep.skipped:
            parts.append(f"<li><code>{html.escape(jid)}</code> {html.escape(label)}: "
                         f"{html.escape(state)}{' – ' + html.escape(reason) if reason else ''}</li>")
        parts.append("</ul>")
    parts.append("<h2>Figures</h2>")
    for fname, title in rep.figures:
        parts.append(f"<figure><a href='{html.escape(fname)}'><img src='{html.escape(fname)}' "
                     f"alt='{html.escape(title)}'></a><figcaption>{html.escape(title)}</figcaption></figure>")
    if rep.figures_skipped:
        parts.append("<h3>Figures not written</h3><ul>")
        for fname, reason in rep.figures_skipped:
            parts.append(f"<li>{html.escape(fname)}: {html.escape(reason)}</li>")
        parts.append("</ul>")
    parts.append("</body></html>\n")
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text("\n".join(parts))
    tmp.replace(path)
