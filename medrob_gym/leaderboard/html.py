"""``index.html``: the leaderboard as one self-contained static page.

The page works from ``file://`` and offline: CSS and the sorting script are inline, images are
files beside it (``plots/``, ``replays/``), nothing is fetched from a CDN or a server. Without
JavaScript it is complete (tables ranked best first, every image with an alt text); the script
only adds sorting by any column (click a column header; click again to reverse).
"""

from __future__ import annotations

import html
from collections.abc import Mapping, Sequence
from typing import Any

from medrob_gym.leaderboard.columns import METRICS, fmt

__all__ = ["render_html"]

_CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", sans-serif; margin: 2rem auto;
       max-width: 72rem; padding: 0 1rem; color: #1b1f24; line-height: 1.45; }
h1 { font-size: 1.6rem; } h2 { margin-top: 2.5rem; border-bottom: 1px solid #d0d7de; }
table { border-collapse: collapse; margin: 0.5rem 0 1rem; font-size: 0.9rem; }
caption { text-align: left; font-weight: 600; padding: 0.3rem 0; }
th, td { padding: 0.25rem 0.6rem; border-bottom: 1px solid #d8dee4; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
th button { font: inherit; font-weight: 600; background: none; border: 0; padding: 0;
            cursor: pointer; color: inherit; }
th[aria-sort="ascending"] button::after { content: " \\25B2"; }
th[aria-sort="descending"] button::after { content: " \\25BC"; }
tr.tie td:first-child::after { content: " \\2248"; color: #0969da; }
.ci { color: #57606a; font-size: 0.85em; }
.kind-rl td.agent { color: #bc4c00; } .kind-reference td.agent { color: #57606a; }
figure { margin: 1rem 0; } figure img { max-width: 100%; border: 1px solid #d0d7de; }
figcaption { font-size: 0.85rem; color: #57606a; }
dl.protocol dt { font-weight: 600; } dl.protocol dd { margin: 0 0 0.4rem 1rem; }
"""

# Sorting: a column's cells carry their numeric value in data-sort; rows keep their rank order
# as the tie-breaker. Plain DOM code (no library): it is 20 lines and has to work offline.
_JS = """
document.querySelectorAll("table.leaderboard").forEach(function (table) {
  var heads = table.querySelectorAll("thead th");
  heads.forEach(function (th, col) {
    var button = th.querySelector("button");
    if (!button) { return; }
    button.addEventListener("click", function () {
      var asc = th.getAttribute("aria-sort") !== "ascending";
      heads.forEach(function (h) { h.removeAttribute("aria-sort"); });
      th.setAttribute("aria-sort", asc ? "ascending" : "descending");
      var body = table.tBodies[0];
      var rows = Array.prototype.slice.call(body.rows);
      rows.sort(function (a, b) {
        var x = a.cells[col].dataset.sort, y = b.cells[col].dataset.sort;
        var nx = parseFloat(x), ny = parseFloat(y), c;
        if (!isNaN(nx) && !isNaN(ny)) { c = nx - ny; } else { c = String(x).localeCompare(y); }
        if (c === 0) { c = a.dataset.rank - b.dataset.rank; return c; }
        return asc ? c : -c;
      });
      rows.forEach(function (r) { body.appendChild(r); });
    });
  });
});
"""


def _e(x: object) -> str:
    return html.escape(str(x), quote=True)


def _num(x: float | None) -> str:
    """Three significant digits, as the Markdown table (``–`` for a missing value)."""
    return fmt(x)


def _sort_value(x: float | None) -> str:
    return "" if x is None else repr(float(x))


def _table(
    caption: str,
    rows: Sequence[Mapping[str, Any]],
    metric_keys: Sequence[str],
    kinds: Mapping[str, str],
) -> str:
    primary = rows[0].get("primary_metric") if rows else None
    heads = ["rank", "agent"]
    if primary:
        title = METRICS.get(primary, (primary, False))[0]
        heads.append(f"{title} ↓ (95 % CI)")
    heads.append("return (mean ± std)")
    others = [k for k in metric_keys if k != primary]
    for k in others:
        title, higher = METRICS.get(k, (k, False))
        heads.append(f"{title} {'↑' if higher else '↓'}")
    heads += ["episodes", "µs/step"]
    out = [
        '<table class="leaderboard">',
        f"<caption>{_e(caption)}</caption>",
        "<thead><tr>"
        + "".join(f'<th scope="col"><button type="button">{_e(h)}</button></th>' for h in heads)
        + "</tr></thead>",
        "<tbody>",
    ]
    for i, r in enumerate(rows, 1):
        rank = r.get("rank", i)
        tie = bool(r.get("tied_with_best")) and rank != 1
        kind = kinds.get(str(r["agent"]), "classical")
        cls = f"kind-{kind}" + (" tie" if tie else "")
        cells = [
            f'<td class="num" data-sort="{rank}">{rank}</td>',
            f'<td class="agent" data-sort="{_e(r["agent"])}"><code>{_e(r["agent"])}</code></td>',
        ]
        if primary:
            mean = r["metrics"].get(primary)
            ci = (r.get("metrics_ci95") or {}).get(primary)
            ci_text = f' <span class="ci">[{_num(ci[0])}, {_num(ci[1])}]</span>' if ci else ""
            cells.append(
                f'<td class="num" data-sort="{_sort_value(mean)}">{_num(mean)}{ci_text}</td>'
            )
        cells.append(
            f'<td class="num" data-sort="{_sort_value(r["return_mean"])}">'
            f"{_num(r['return_mean'])} ± {_num(r['return_std'])}</td>"
        )
        for k in others:
            v = r["metrics"].get(k)
            cells.append(f'<td class="num" data-sort="{_sort_value(v)}">{_num(v)}</td>')
        episodes = r.get("episodes", len(r.get("seeds", ())))
        cells.append(f'<td class="num" data-sort="{episodes}">{episodes}</td>')
        us = r.get("us_per_step")
        cells.append(f'<td class="num" data-sort="{_sort_value(us)}">{_num(us)}</td>')
        agent = _e(r["agent"])
        out.append(f'<tr class="{cls}" data-rank="{i}" data-agent="{agent}">{"".join(cells)}</tr>')
    out += ["</tbody>", "</table>"]
    return "\n".join(out)


def _figure(src: str, alt: str, caption: str) -> str:
    return (
        f'<figure><img src="{_e(src)}" alt="{_e(alt)}" loading="lazy">'
        f"<figcaption>{_e(caption)}</figcaption></figure>"
    )


def _protocol(document: Mapping[str, Any]) -> str:
    proto = document.get("protocol")
    items: list[tuple[str, Any]] = [("profile", document.get("profile", ""))]
    envs_table = ""
    if isinstance(proto, Mapping):
        items.append(("protocol version", proto.get("version", "")))
        keys = ("splits", "ranking", "intervals", "ties")
        items += [(k, proto[k]) for k in keys if k in proto]
        envs = proto.get("envs")
        if isinstance(envs, Mapping):
            body = []
            for env, e in envs.items():
                ds = e.get("datasets", {}) if isinstance(e, Mapping) else {}
                for k, v in ds.items():
                    seeds = ", ".join(map(str, v.get("seeds", [])))
                    what = f"{v.get('n_episodes')} ({v.get('episodes')}; seeds {seeds})"
                    body.append(
                        f'<tr><th scope="row">{_e(env)}</th><td>{_e("" if k == "-" else k)}</td>'
                        f"<td>{_e(e.get('primary_metric') or 'return')}</td>"
                        f"<td>{_e(v.get('split') or 'none (all of it)')}</td><td>{_e(what)}</td></tr>"
                    )
            envs_table = (
                '<table class="protocol"><caption>What each table scores</caption><thead><tr>'
                '<th scope="col">env</th><th scope="col">dataset</th>'
                '<th scope="col">primary metric</th>'
                '<th scope="col">split</th><th scope="col">episodes</th></tr></thead><tbody>'
                + "".join(body)
                + "</tbody></table>"
            )
    items.append(
        ("versions", ", ".join(f"{k} {v}" for k, v in (document.get("versions") or {}).items()))
    )
    dl = "".join(f"<dt>{_e(k)}</dt><dd>{_e(v)}</dd>" for k, v in items)
    return f'<dl class="protocol">{dl}</dl>{envs_table}'


def render_html(
    document: Mapping[str, Any],
    *,
    plots: Mapping[str, Sequence[tuple[str, str]]] | None = None,
    replays: Mapping[tuple[str, str | None], Sequence[tuple[str, str]]] | None = None,
    kinds: Mapping[str, Mapping[str, str]] | None = None,
) -> str:
    """The page for a ``leaderboard.json`` document.

    Args:
        document: the ``leaderboard.json`` content (``profile``, ``versions``, ``rows``, and
            ``protocol`` when the run has one).
        plots: env id -> ``[(relative path, description), ...]`` of its plots.
        replays: (env id, dataset) -> ``[(relative path, agent), ...]``: replay strips of the
            top agents' episodes.
        kinds: env id -> agent -> kind (``classical``, ``rl``, ``reference``), for colouring.

    Returns:
        The HTML text (UTF-8, no external resources).
    """
    from medrob_gym.leaderboard.stats import few_episodes_note  # scipy: imported on use

    rows = list(document.get("rows", ()))
    plots = plots or {}
    replays = replays or {}
    kinds = kinds or {}
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        f"<title>medrob_gym leaderboard ({_e(document.get('profile', ''))})</title>",
        f"<style>{_CSS}</style></head><body>",
        "<header><h1>medrob_gym leaderboard</h1>",
        "<p>Every agent on every environment, scored the same way on the same episodes. "
        "Rows are ranked best first; ≈ marks rows statistically tied with the best (a paired "
        "test on the same episodes). Click a column header to sort by it. Data: "
        '<a href="leaderboard.json">leaderboard.json</a>, '
        '<a href="leaderboard.md">leaderboard.md</a>.</p></header>',
        "<main>",
        "<section><h2>Protocol</h2>",
        _protocol(document),
        "</section>",
    ]
    for env in dict.fromkeys(r["env"] for r in rows):
        env_rows = [r for r in rows if r["env"] == env]
        present = {k for r in env_rows for k in r["metrics"]}
        keys = [k for k in METRICS if k in present] or sorted(present)
        parts.append(f'<section aria-labelledby="{_e(env)}"><h2 id="{_e(env)}">{_e(env)}</h2>')
        for ds in dict.fromkeys(r.get("dataset") for r in env_rows):
            sub = [r for r in env_rows if r.get("dataset") == ds]
            split = sub[0].get("split")
            caption = (
                env + (f", dataset {ds}" if ds else "") + (f", {split} split" if split else "")
            )
            note = few_episodes_note(len(sub[0].get("seeds", ())))
            if note is not None:
                caption += f" ({note})"
            parts.append(_table(caption, sub, keys, kinds.get(env, {})))
            for src, agent in replays.get((env, ds), ()):
                parts.append(
                    _figure(
                        src,
                        f"replay of {agent} on {env}" + (f" ({ds})" if ds else ""),
                        f"{agent}: frames of one test episode",
                    )
                )
        for src, desc in plots.get(env, ()):
            parts.append(_figure(src, desc, desc))
        parts.append("</section>")
    parts += ["</main>", f"<script>{_JS}</script>", "</body></html>"]
    return "\n".join(parts) + "\n"
