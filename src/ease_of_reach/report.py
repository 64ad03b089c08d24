"""``ers report``: one static, self-contained HTML page of a run folder.

A run folder is what one of the commands wrote:

* ``ers exact`` / ``ers estimate``: ``map.json`` (+ ``grasps.jsonl``, ``heatmap.png``);
* ``ers place``: ``place.json`` + ``placement.png``;
* ``ers evaluate``: ``summary.json`` + ``summary.md`` and one folder per scene with ``figure6.png``,
  ``figure7.png``, ``exact.json``, ``estimate.json`` (and that scene's ``summary.json``).

The page holds the run's figures (PNG embedded as ``data:image/png;base64`` URIs), its key numbers (a
table) and the scene (YAML in a ``<pre>``). It loads nothing from the network. It is written through a
temporary file and a rename (default ``RUN_DIR/report.html``).
"""

from __future__ import annotations

import base64
import datetime as _dt
import html
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ErsError
from .fileio import atomic_write_text, read_json

__all__ = ["build_report", "write_report", "run_kind"]

_CSS = """
body { font-family: system-ui, -apple-system, 'Segoe UI', sans-serif; margin: 2em auto; max-width: 1100px;
       color: #222; background: #fff; padding: 0 1em; }
h1 { font-size: 1.6em; border-bottom: 3px solid #2b6cb0; padding-bottom: .2em; }
h2 { font-size: 1.25em; margin-top: 1.6em; color: #2b6cb0; }
table { border-collapse: collapse; margin: .6em 0; }
th, td { border: 1px solid #bbb; padding: .25em .6em; text-align: left; }
th { background: #e8f0fa; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
pre { background: #f4f4f4; border: 1px solid #ddd; padding: .8em; overflow-x: auto; font-size: .85em; }
figure { margin: 1em 0; }
figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { font-size: .85em; color: #555; }
.ok { color: #1a7f37; font-weight: bold; } .bad { color: #c62828; font-weight: bold; }
"""


def run_kind(run_dir: Path) -> str:
    """``exact``, ``estimate``, ``place`` or ``evaluate``; :class:`ErsError` if ``run_dir`` is not a run."""
    run_dir = Path(run_dir)
    if not run_dir.exists():
        raise ErsError(f"{run_dir}: no such folder")
    if not run_dir.is_dir():
        raise ErsError(f"{run_dir}: not a folder (give a run folder)")
    if (run_dir / "summary.json").is_file() and (any(run_dir.glob("*/figure6.png")) or (run_dir / "summary.md").is_file()):
        return "evaluate"
    if (run_dir / "place.json").is_file():
        return "place"
    if (run_dir / "map.json").is_file():
        kind = _read_json(run_dir / "map.json").get("kind")
        if kind in ("exact", "estimate"):
            return kind
        raise ErsError(f"{run_dir / 'map.json'}: kind: must be 'exact' or 'estimate' (got {kind!r})")
    raise ErsError(f"{run_dir}: not a run folder (no map.json, place.json or summary.json: "
                   f"make one with `ers exact`, `ers estimate`, `ers place` or `ers evaluate`)")


def _read_json(path: Path) -> dict:
    data = read_json(path)
    if not isinstance(data, dict):
        raise ErsError(f"{path}: <top level>: must be a mapping")
    return data


def _fmt(v: Any) -> str:
    if v is None:
        return "—"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        if not math.isfinite(v):
            return str(v)
        return f"{v:.4g}" if abs(v) < 1e4 else f"{v:.0f}"
    if isinstance(v, (list, tuple)):
        return "(" + ", ".join(_fmt(x) for x in v) + ")"
    return str(v)


def _table(rows: list[tuple[str, Any]]) -> str:
    out = ["<table class='numbers'>", "<tr><th>quantity</th><th>value</th></tr>"]
    for k, v in rows:
        cls = " class='num'" if isinstance(v, (int, float)) and not isinstance(v, bool) else ""
        out.append(f"<tr><th>{html.escape(k)}</th><td{cls}>{html.escape(_fmt(v))}</td></tr>")
    out.append("</table>")
    return "\n".join(out)


def _grid_table(header: list[str], rows: list[list[Any]]) -> str:
    out = ["<table>", "<tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in header) + "</tr>"]
    for r in rows:
        out.append("<tr>" + "".join(
            f"<td class='num'>{html.escape(_fmt(v))}</td>" if isinstance(v, (int, float)) and not isinstance(v, bool)
            else f"<td>{html.escape(_fmt(v))}</td>" for v in r) + "</tr>")
    out.append("</table>")
    return "\n".join(out)


def _figure(path: Path, caption: str) -> str:
    if not path.is_file():
        return f"<p><em>{html.escape(path.name)}: missing</em></p>"
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    return (f"<figure><img alt='{html.escape(path.name)}' src='data:image/png;base64,{data}'>"
            f"<figcaption>{html.escape(caption)} ({html.escape(path.name)})</figcaption></figure>")


def _scene_yaml(scene: dict | None) -> str:
    if not scene:
        return "<p><em>no scene recorded in this run</em></p>"
    import yaml

    text = yaml.safe_dump(scene, sort_keys=False, default_flow_style=None)
    return f"<pre class='scene'>{html.escape(text)}</pre>"


def _map_numbers(d: dict) -> list[tuple[str, Any]]:
    ers = np.asarray(d["ers"], float)
    x, y = np.asarray(d["x"], float), np.asarray(d["y"], float)
    iy, ix = np.unravel_index(int(np.argmax(ers)), ers.shape)
    rows: list[tuple[str, Any]] = [
        ("kind", d.get("kind")),
        ("cells (x × y)", f"{len(x)} × {len(y)}"),
        ("max ERS", float(ers.max())),
        ("mean ERS", float(ers.mean())),
        ("cells with ERS > 0", int((ers > 0).sum())),
        ("best cell x (m)", float(x[ix])),
        ("best cell y (m)", float(y[iy])),
    ]
    if d.get("cdgt") is not None:
        rows.append(("max CDGT", int(np.asarray(d["cdgt"]).max())))
    if d.get("cdgt_max_empty") is not None:
        rows.append(("max CDGT, empty scene", int(d["cdgt_max_empty"])))
    rows.append(("seconds", float(d.get("seconds", 0.0))))
    if d.get("seed") is not None:
        rows.append(("seed", d["seed"]))
    return rows


def _section_map(run_dir: Path) -> tuple[str, str]:
    d = _read_json(run_dir / "map.json")
    for key in ("x", "y", "ers"):
        if key not in d:
            raise ErsError(f"{run_dir / 'map.json'}: {key}: field required")
    body = ["<h2>Key numbers</h2>", _table(_map_numbers(d)),
            "<h2>Figures</h2>", _figure(run_dir / "heatmap.png", f"ERS map ({d.get('kind')})")]
    grasps = run_dir / "grasps.jsonl"
    if grasps.is_file():
        counts: dict[str, int] = {}
        xs, ys = np.asarray(d["x"], dtype=float), np.asarray(d["y"], dtype=float)
        foreign = False  # a line whose base is none of the map's cells (within the files' rounding)
        for line in grasps.read_text(encoding="utf-8").splitlines():
            try:
                rec = json.loads(line)
                st = rec.get("status", "?")
                bx, by = (float(v) for v in rec["base_world"][:2])
            except (ValueError, TypeError, KeyError, IndexError, AttributeError):
                continue
            counts[st] = counts.get(st, 0) + 1
            foreign = foreign or np.min(np.abs(xs - bx)) > 2e-6 or np.min(np.abs(ys - by)) > 2e-6
        # the grasps of this map only: an exact map's, at its cells (a folder written again by another
        # command keeps the grasps.jsonl of the run before: an estimate counts no grasps)
        if counts and (d.get("kind") != "exact" or foreign):
            body += ["<h2>Grasp outcomes</h2>", f"<p>{html.escape(str(grasps))} is left out: it is not this map's "
                     f"({'an estimate counts no grasps' if d.get('kind') != 'exact' else 'its bases are not the map cells'}; "
                     "a run written into the folder of another)</p>"]
            print(f"ers: warning: {grasps}: not this map's grasps (another run's, in the same folder): left out "
                  "of the report", file=sys.stderr)
        elif counts:
            body += ["<h2>Grasp outcomes (all cells × directions)</h2>",
                     _grid_table(["status", "count"], [[k, v] for k, v in sorted(counts.items())])]
    body += ["<h2>Scene</h2>", _scene_yaml(d.get("scene"))]
    return f"ERS map ({d.get('kind')})", "\n".join(body)


def _section_place(run_dir: Path) -> tuple[str, str]:
    d = _read_json(run_dir / "place.json")
    b = d.get("best")
    rows: list[tuple[str, Any]] = [("feasible", bool(d.get("feasible")))]
    if b:
        rows += [("wheelchair x (m)", b["x"]), ("wheelchair y (m)", b["y"]), ("yaw (rad)", b["yaw"]),
                 ("yaw (deg)", float(np.degrees(b["yaw"]))), ("arm base x (m)", b["base_xy"][0]),
                 ("arm base y (m)", b["base_xy"][1]), ("ERS_est at the base", b["ers"]),
                 ("robust ERS_est", b["robust_ers"])]
    rows.append(("seconds", d.get("seconds")))
    v = d.get("verify")
    if v:
        rows += [("exact CDGT at the base", v.get("cdgt")), ("max CDGT, empty scene", v.get("cdgt_max_empty")),
                 ("exact ERS at the base", v.get("ers"))]
    body = ["<h2>Key numbers</h2>", _table(rows)]
    if "path" in d:  # a scene with wheelchair.start: the drive from it
        path = d.get("path") or []
        u = d.get("best_without_drive")
        drive = [("start x, y (m), yaw (rad)", ", ".join(f"{v:.3f}" for v in d.get("start") or [])),
                 ("path length (m)", d.get("path_length")),
                 ("turned (deg)", None if d.get("path_turn") is None else float(np.degrees(d["path_turn"]))),
                 ("path poses", len(path)), ("drive search (s)", d.get("drive_seconds"))]
        if u:
            drive += [("best without the room: x, y (m), yaw (rad)", f"{u['x']:.3f}, {u['y']:.3f}, {u['yaw']:.3f}"),
                      ("best without the room: ERS_est", u["ers"]),
                      ("best without the room: reachable", bool(d.get("best_without_drive_reachable")))]
        body += ["<h2>Drive from the start</h2>", _table(drive)]
    ru = d.get("runners_up") or []
    if ru:
        body += ["<h2>Runners-up</h2>", _grid_table(
            ["#", "x (m)", "y (m)", "yaw (rad)", "base x (m)", "base y (m)", "ERS_est", "robust"],
            [[i, p["x"], p["y"], p["yaw"], p["base_xy"][0], p["base_xy"][1], p["ers"], p["robust_ers"]]
             for i, p in enumerate(ru, start=2)])]
    if v and v.get("statuses"):
        body += ["<h2>Exact check per direction</h2>", "<table><tr><th>direction</th><th>status</th></tr>"]
        for k, st in enumerate(v["statuses"]):
            cls = "ok" if st == "ok" else "bad"
            body.append(f"<tr><td class='num'>{k}</td><td class='{cls}'>{html.escape(st)}</td></tr>")
        body.append("</table>")
    body += ["<h2>Figures</h2>", _figure(run_dir / "placement.png", "Chosen wheelchair pose over the ERS estimate"),
             "<h2>Scene</h2>", _scene_yaml(d.get("scene"))]
    return "Wheelchair placement", "\n".join(body)


_EVAL_COLUMNS = [("scene", "scene"), ("obstacles", "obstacles"), ("are", "ARE"), ("type1", "type 1"),
                 ("type2", "type 2"), ("type3", "type 3"), ("chosen_ers_est", "chosen ERS_est"),
                 ("chosen_ers_exact", "chosen ERS exact"), ("placement_quality", "placement quality"),
                 ("exact_seconds", "exact s"), ("estimate_seconds", "estimate s")]


def _section_evaluate(run_dir: Path) -> tuple[str, str]:
    d = _read_json(run_dir / "summary.json")
    rows = d.get("scenes")
    if rows is None and "scene" in d:  # a single scene's folder
        rows = [d]
    rows = rows or []
    cols = [(k, label) for k, label in _EVAL_COLUMNS if any(k in r for r in rows)]
    extra = sorted({k for r in rows for k, v in r.items()
                    if isinstance(v, (int, float)) and not isinstance(v, bool) and k not in dict(cols)})
    cols += [(k, k) for k in extra]
    body = ["<h2>Key numbers</h2>"]
    top: list[tuple[str, Any]] = [("scenes", len(rows))]
    if "mean_are" in d:
        top.append(("mean ARE", d["mean_are"]))
    if d.get("paper_are"):
        top.append(("paper's mean ARE (same scenes)", float(np.mean(d["paper_are"][:max(1, len(rows))]))))
    body.append(_table(top))
    if rows:
        body.append(_grid_table([label for _, label in cols], [[r.get(k) for k, _ in cols] for r in rows]))
    md = run_dir / "summary.md"
    if md.is_file():
        body += ["<h2>summary.md</h2>", f"<pre>{html.escape(md.read_text(encoding='utf-8'))}</pre>"]
    for r in rows:
        name = str(r.get("scene", ""))
        sd = run_dir / name
        if not name or not sd.is_dir():
            continue
        body.append(f"<h2>Scene {html.escape(name)}</h2>")
        body.append(_figure(sd / "figure6.png", f"{name}: exact ERS vs estimate (Figure 6)"))
        body.append(_figure(sd / "figure7.png", f"{name}: error types (Figure 7)"))
        scene = None
        for fn in ("exact.json", "estimate.json"):
            if (sd / fn).is_file():
                scene = _read_json(sd / fn).get("scene")
                if scene:
                    break
        body.append(_scene_yaml(scene))
    return "Evaluation: exact vs estimate", "\n".join(body)


def build_report(run_dir: str | Path) -> str:
    """The HTML text of the report of ``run_dir``."""
    run_dir = Path(run_dir)
    kind = run_kind(run_dir)
    section = {"exact": _section_map, "estimate": _section_map, "place": _section_place,
               "evaluate": _section_evaluate}[kind]
    try:
        title, body = section(run_dir)
    except (KeyError, TypeError, IndexError, ValueError) as exc:
        raise ErsError(f"{run_dir}: malformed {kind} run: {type(exc).__name__}: {exc}") from None
    when = _dt.datetime.now().strftime("%Y-%m-%d %H:%M")
    return (
        "<!DOCTYPE html>\n<html lang='en'>\n<head>\n<meta charset='utf-8'>\n"
        "<meta http-equiv='Content-Security-Policy' content=\"default-src 'none'; img-src data:; "
        "style-src 'unsafe-inline'\">\n"
        f"<title>{html.escape(title)} — {html.escape(run_dir.name)}</title>\n<style>{_CSS}</style>\n</head>\n<body>\n"
        f"<h1>{html.escape(title)}</h1>\n"
        f"<p>Run folder <code>{html.escape(str(run_dir.resolve()))}</code> (kind <b>{kind}</b>); "
        f"report made {when} by <code>ers report</code>.</p>\n{body}\n</body>\n</html>\n"
    )


def write_report(run_dir: str | Path, out: str | Path | None = None) -> Path:
    """Write the report of ``run_dir`` to ``out`` (default ``RUN_DIR/report.html``) atomically; its path."""
    run_dir = Path(run_dir)
    text = build_report(run_dir)
    out = Path(out) if out is not None else run_dir / "report.html"
    if out.is_dir():
        raise ErsError(f"{out}: --out: is a directory (give the report's file name)")
    try:
        atomic_write_text(out, text)
    except OSError as exc:
        raise ErsError(f"{out}: cannot write the report: {exc.strerror or exc}") from None
    return out
